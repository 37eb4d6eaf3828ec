#pragma once
// Motion estimators behind one interface, chosen by name.
//
//   name            output   what
//   dis-ultrafast   flow     cv::DISOpticalFlow, PRESET_ULTRAFAST   (Kroeger et al. 2016)
//   dis-fast        flow     cv::DISOpticalFlow, PRESET_FAST
//   dis-medium      flow     cv::DISOpticalFlow, PRESET_MEDIUM
//   farneback       flow     cv::calcOpticalFlowFarneback(pyr 0.5, 3 levels, win 15, 3 its,
//                            poly_n 5, poly_sigma 1.2)                 (Farneback 2003)
//   tvl1            flow     cv::optflow::DualTVL1OpticalFlow, OpenCV defaults except the
//                            pyramid scale step 0.5 (default 0.8: with 5 levels it leaves
//                            the sprites' motion too large at the coarsest level; agent EPE
//                            1.95 -> 1.11 px on the test sprite) (Zach, Pock, Bischof 2007)
//   oracle          flow     the environment's ground-truth flow (trajectory gt_flow), at
//                            the stored size; throws if the trajectory has none
//   diff            rgb      frame difference, the analogue of the paper's LAOF-Delta
//                            ablation (which differences DINOv2 features instead of pixels):
//                            out_c = |o_t+1,c - o_t,c| for c in R,G,B (uint8, exact), so no
//                            change is black like zero flow. It is not a flow and has no EPE;
//                            it is not coloured by flow_to_rgb (no hue, no sigma); it is
//                            resized to the stored size bicubically like the flow RGB.
//
// The flow estimators work on 8-bit grey (cv::COLOR_RGB2GRAY of the RGB frames) and return
// CV_32FC2 (u, v) = (dx, dy) in pixels at the frames' size. Instances are NOT thread-safe:
// one per thread. All of them are deterministic and single-threaded (opencv_threads.h).
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace laof::flow {

enum class Output { kFlow, kRgb };

struct MotionInput {
  cv::Mat frame0, frame1;  // CV_8UC3 RGB at the compute (render) size, o_t and o_t+1
  cv::Mat gt_flow;         // CV_32FC2 ground-truth flow o_t -> o_t+1 at the stored size, or empty
};

class Estimator {
 public:
  virtual ~Estimator() = default;
  virtual std::string name() const = 0;
  virtual Output output() const = 0;
  // kFlow: CV_32FC2 at the flow's own resolution (frames' size; stored size for the oracle).
  // kRgb:  CV_8UC3 at the frames' size.
  virtual cv::Mat estimate(const MotionInput& in) = 0;
};

// All names, in the order of the table above.
const std::vector<std::string>& estimator_names();
// The estimators that compute flow from pixels (the table without oracle and diff).
const std::vector<std::string>& real_estimator_names();
// Throws std::invalid_argument naming the unknown estimator and listing the known ones.
std::unique_ptr<Estimator> make_estimator(const std::string& name);

// RGB (CV_8UC3) -> 8-bit grey; what the flow estimators see.
cv::Mat to_grey(const cv::Mat& rgb);

}  // namespace laof::flow
