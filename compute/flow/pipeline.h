#pragma once
// The per-trajectory flow pipeline: estimate, colour, mask.
//
// For each t in [0, T-1) with stored frames o_t, o_t+1 (H x W) and compute frames r_t, r_t+1 at
// the compute (render) size (H*scale x W*scale):
//   flow estimators:  obs_of[t] = resize_bicubic(flow_to_rgb(estimate(r_t, r_t+1), sigma), HxW)
//                     where flow_to_rgb normalises by the diagonal of the size the flow was
//                     computed at (the oracle's flow is at the stored size: no resize);
//   diff:             obs_of[t] = resize_bicubic(|r_t+1 - r_t|, HxW)
//   mask:             (mask_t, mask_nums[t]) = compute_mask(spec, o_t, gt_mask[t]); a colour
//                     prompt with real renders (obs_render or a caller's) is segmented on r_t
//                     instead and reduced to H x W (compute_mask_render), as the paper ran
//                     LangSAM on its 512 px renders
//   obs_sam[t] = mask_t * obs_of[t]
// and at t = T-1 (no next frame) obs_of = obs_sam = 0 (zero motion is black) while mask_nums
// is still the count on o_T-1.
// Compute frames r_t (ComputeFrames below), in this order of preference:
//   1. a caller's RenderFrame (e.g. an environment re-rendering the episode);
//   2. the trajectory's own renders obs_render (R x R, written by the generator with
//      store_render) when scale is 0 (auto) or R == H * scale;
//   3. bicubic upsampling of o_t by `scale` (scale 0 without renders, or 1: r_t = o_t).
//
// The result is a pure function of (trajectory, settings[, renders]): trajectories are
// independent, each runs single-threaded, so it does not matter which thread or worker
// computes which trajectory.
#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "data/trajectory.h"
#include "flow/estimator.h"
#include "flow/mask.h"

namespace laof::flow {

// Bump when the pipeline's output for the same settings changes (recorded in files).
inline constexpr int kFlowVersion = 1;

struct FlowSettings {
  std::string estimator = "dis-medium";
  std::string mask = "none";  // mask spec (mask.h)
  double sigma = 0.01;
  int scale = 0;     // compute size = stored size * scale; 0: auto (the render
                     // size when obs_render is stored, else the stored size)
  int min_area = 3;  // colour masks: smallest component kept

  // Throws std::invalid_argument for an unknown estimator, a bad mask, sigma <= 0, scale
  // outside [0, 16].
  void validate() const;
  // The file attributes that record these settings (flow_estimator, flow_mask, flow_sigma
  // (printed %.17g), flow_scale, flow_min_area, flow_version).
  data::Attributes attributes() const;
  // True when attrs record exactly these settings and this kFlowVersion.
  bool recorded_in(const data::Attributes& attrs) const;
  std::string describe() const;  // one line for logs
};

struct TrajectoryFlow {
  std::vector<uint8_t> obs_of;    // T*H*W*3
  std::vector<uint8_t> obs_sam;   // T*H*W*3
  std::vector<int8_t> mask_nums;  // T
};

// Frame t at the compute size (CV_8UC3 RGB, H*scale x W*scale).
using RenderFrame = std::function<cv::Mat(int t)>;

// Views of one step of a trajectory (no copies; valid while the trajectory lives).
cv::Mat obs_view(const data::Trajectory& tr, int t);      // CV_8UC3 H x W
cv::Mat gt_flow_view(const data::Trajectory& tr, int t);  // CV_32FC2 or empty
cv::Mat gt_mask_view(const data::Trajectory& tr, int t);  // CV_8UC1 or empty
// Bicubic upsampling of a stored frame by an integer factor (returns the input for 1).
cv::Mat upscale_frame(const cv::Mat& stored, int scale);

// The frames an estimator sees for one trajectory (see the order above).
class ComputeFrames {
 public:
  ComputeFrames(const data::Trajectory& tr, int scale, const RenderFrame& render = {});
  cv::Mat frame(int t) const;  // CV_8UC3 RGB at size()
  cv::Size size() const { return size_; }
  const char* source() const;  // "caller", "obs_render", "upsampled" or "stored"
  bool real_renders() const;   // caller or obs_render: frames rendered at the compute size

 private:
  const data::Trajectory& tr_;
  RenderFrame render_;
  enum class Src { kCaller, kRender, kUpsample } src_ = Src::kUpsample;
  int scale_ = 1;
  cv::Size size_;
};

// The mask of step t as FlowPipeline::run computes it: a colour prompt on the real render
// when `frames` has one, else on o_t; gt and none as compute_mask.
MaskResult step_mask(const MaskSpec& spec, const data::Trajectory& tr, const ComputeFrames& frames,
                     int t);

class FlowPipeline {
 public:
  explicit FlowPipeline(const FlowSettings& settings);
  const FlowSettings& settings() const { return settings_; }
  Estimator& estimator() { return *estimator_; }
  const MaskSpec& mask_spec() const { return mask_; }

  // Throws std::invalid_argument naming the missing field (gt_flow for the oracle, gt_mask
  // for mask "gt") or a bad shape.
  // `masks`: this trajectory's masks() computed beforehand (e.g. by the job's reader thread,
  // so that the compute threads only estimate and colour); the result is the same.
  TrajectoryFlow run(const data::Trajectory& tr, const RenderFrame& render = {},
                     const std::vector<MaskResult>* masks = nullptr);
  // The checks run() makes before computing anything (throws as run()).
  void check(const data::Trajectory& tr) const;
  // The mask of every step as run() computes it without a RenderFrame (step_mask).
  std::vector<MaskResult> masks(const data::Trajectory& tr) const;

  // One step's flow RGB at the stored size from compute frames (and gt flow for the oracle):
  // colour_motion(estimate(...)).
  cv::Mat motion_rgb(const cv::Mat& r0, const cv::Mat& r1, const cv::Mat& gt_flow, cv::Size stored);
  // The estimator's raw output for one step (CV_32FC2 flow, or CV_8UC3 for diff).
  cv::Mat estimate(const cv::Mat& r0, const cv::Mat& r1, const cv::Mat& gt_flow);

 private:
  FlowSettings settings_;
  std::unique_ptr<Estimator> estimator_;
  MaskSpec mask_;
};

// The steps after the estimator, split out so that they can run on another thread than the
// estimator (the flow job does so; the result is the same, they are pure functions):
// colour_motion: an estimator's output -> RGB at `stored` (flow: flow_to_rgb_stored with
// s.sigma; CV_8UC3 (diff): resize_rgb_bicubic);
cv::Mat colour_motion(const FlowSettings& s, const cv::Mat& motion, cv::Size stored);
// colour_step: colour_motion, then writes obs_of[t] (H*W*3 bytes at obs_of) and
// obs_sam[t] = mask * obs_of[t] (apply_mask) at obs_sam.
void colour_step(const FlowSettings& s, const cv::Mat& motion, const cv::Mat& mask, int H, int W,
                 uint8_t* obs_of, uint8_t* obs_sam);

// Checks that a trajectory's arrays match T, H, W (throws std::invalid_argument naming the
// field) before any pixel is read.
void check_trajectory_shapes(const data::Trajectory& tr);

}  // namespace laof::flow
