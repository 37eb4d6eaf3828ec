#include "flow/pipeline.h"

#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "flow/flow_rgb.h"
#include "flow/opencv_threads.h"

namespace laof::flow {

void FlowSettings::validate() const {
  (void)make_estimator(estimator);
  (void)parse_mask_spec(mask, min_area);
  if (!(sigma > 0.0)) throw std::invalid_argument("flow: sigma must be > 0");
  if (scale < 0 || scale > 16)
    throw std::invalid_argument("flow: scale must be in [0, 16] (0: auto)");
}

data::Attributes FlowSettings::attributes() const {
  char s[64];
  std::snprintf(s, sizeof s, "%.17g", sigma);
  return {{"flow_estimator", estimator},
          {"flow_mask", mask},
          {"flow_sigma", s},
          {"flow_scale", std::to_string(scale)},
          {"flow_min_area", std::to_string(min_area)},
          {"flow_version", std::to_string(kFlowVersion)}};
}

bool FlowSettings::recorded_in(const data::Attributes& attrs) const {
  for (const auto& [k, v] : attributes()) {
    const auto it = attrs.find(k);
    if (it == attrs.end() || it->second != v) return false;
  }
  return true;
}

std::string FlowSettings::describe() const {
  char s[64];
  std::snprintf(s, sizeof s, "%g", sigma);
  return "estimator=" + estimator + " mask=" + mask + " sigma=" + s +
         " scale=" + std::to_string(scale) + " min_area=" + std::to_string(min_area);
}

void check_trajectory_shapes(const data::Trajectory& tr) {
  if (tr.T < 1 || tr.H < 1 || tr.W < 1)
    throw std::invalid_argument("trajectory: T, H, W must be positive");
  const size_t hw = static_cast<size_t>(tr.H) * static_cast<size_t>(tr.W);
  const size_t T = static_cast<size_t>(tr.T);
  if (tr.obs.size() != T * hw * 3) throw std::invalid_argument("trajectory: obs is not T*H*W*3");
  if (!tr.gt_flow.empty() && tr.gt_flow.size() != T * hw * 2)
    throw std::invalid_argument("trajectory: gt_flow is not T*H*W*2");
  if (!tr.gt_mask.empty() && tr.gt_mask.size() != T * hw)
    throw std::invalid_argument("trajectory: gt_mask is not T*H*W");
}

cv::Mat obs_view(const data::Trajectory& tr, int t) {
  const size_t off = static_cast<size_t>(t) * static_cast<size_t>(tr.H) * tr.W * 3;
  return cv::Mat(tr.H, tr.W, CV_8UC3, const_cast<uint8_t*>(tr.obs.data() + off));
}

cv::Mat gt_flow_view(const data::Trajectory& tr, int t) {
  if (tr.gt_flow.empty()) return {};
  const size_t off = static_cast<size_t>(t) * static_cast<size_t>(tr.H) * tr.W * 2;
  return cv::Mat(tr.H, tr.W, CV_32FC2, const_cast<float*>(tr.gt_flow.data() + off));
}

cv::Mat gt_mask_view(const data::Trajectory& tr, int t) {
  if (tr.gt_mask.empty()) return {};
  const size_t off = static_cast<size_t>(t) * static_cast<size_t>(tr.H) * tr.W;
  return cv::Mat(tr.H, tr.W, CV_8UC1, const_cast<uint8_t*>(tr.gt_mask.data() + off));
}

cv::Mat upscale_frame(const cv::Mat& stored, int scale) {
  if (scale == 1) return stored;
  cv::Mat out;
  cv::resize(stored, out, cv::Size(stored.cols * scale, stored.rows * scale), 0, 0,
             cv::INTER_CUBIC);
  return out;
}

ComputeFrames::ComputeFrames(const data::Trajectory& tr, int scale, const RenderFrame& render)
    : tr_(tr), render_(render) {
  const bool has_render = tr.render_size > 0 && !tr.obs_render.empty();
  if (render_) {
    src_ = Src::kCaller;
    size_ = render_(0).size();
  } else if (has_render && (scale == 0 || tr.render_size == tr.H * scale)) {
    src_ = Src::kRender;
    if (tr.H != tr.W) throw std::invalid_argument("obs_render needs square frames");
    if (tr.obs_render.size() != static_cast<size_t>(tr.T) * tr.render_size * tr.render_size * 3)
      throw std::invalid_argument("trajectory: obs_render is not T*R*R*3");
    size_ = cv::Size(tr.render_size, tr.render_size);
  } else {
    scale_ = scale == 0 ? 1 : scale;
    size_ = cv::Size(tr.W * scale_, tr.H * scale_);
  }
}

cv::Mat ComputeFrames::frame(int t) const {
  switch (src_) {
    case Src::kCaller: {
      cv::Mat r = render_(t);
      if (r.type() != CV_8UC3 || r.size() != size_)
        throw std::invalid_argument("render frame " + std::to_string(t) +
                                    " is not CV_8UC3 at the compute size");
      return r;
    }
    case Src::kRender: {
      const size_t n = static_cast<size_t>(tr_.render_size) * tr_.render_size * 3;
      return cv::Mat(tr_.render_size, tr_.render_size, CV_8UC3,
                     const_cast<uint8_t*>(tr_.obs_render.data() + static_cast<size_t>(t) * n));
    }
    case Src::kUpsample:
      break;
  }
  return upscale_frame(obs_view(tr_, t), scale_);
}

bool ComputeFrames::real_renders() const {
  return src_ != Src::kUpsample;
}

const char* ComputeFrames::source() const {
  switch (src_) {
    case Src::kCaller:
      return "caller";
    case Src::kRender:
      return "obs_render";
    case Src::kUpsample:
      break;
  }
  return scale_ == 1 ? "stored" : "upsampled";
}

MaskResult step_mask(const MaskSpec& spec, const data::Trajectory& tr, const ComputeFrames& frames,
                     int t) {
  if (spec.kind == MaskSpec::Kind::kColour && frames.real_renders())
    return compute_mask_render(spec, frames.frame(t), cv::Size(tr.W, tr.H));
  return compute_mask(spec, obs_view(tr, t), gt_mask_view(tr, t));
}

FlowPipeline::FlowPipeline(const FlowSettings& settings) : settings_(settings) {
  single_threaded_opencv();
  settings_.validate();
  estimator_ = make_estimator(settings_.estimator);
  mask_ = parse_mask_spec(settings_.mask, settings_.min_area);
}

cv::Mat FlowPipeline::estimate(const cv::Mat& r0, const cv::Mat& r1, const cv::Mat& gt_flow) {
  return estimator_->estimate(MotionInput{r0, r1, gt_flow});
}

cv::Mat colour_motion(const FlowSettings& s, const cv::Mat& motion, cv::Size stored) {
  if (motion.type() == CV_8UC3) return resize_rgb_bicubic(motion, stored);  // Output::kRgb
  return flow_to_rgb_stored(motion, s.sigma, stored);
}

void colour_step(const FlowSettings& s, const cv::Mat& motion, const cv::Mat& mask, int H, int W,
                 uint8_t* obs_of, uint8_t* obs_sam) {
  const cv::Size stored(W, H);
  const cv::Mat rgb = colour_motion(s, motion, stored);
  if (mask.type() != CV_8UC1 || mask.size() != stored)
    throw std::invalid_argument("colour_step: the mask must be CV_8UC1 at the stored size");
  const size_t row = static_cast<size_t>(W) * 3;
  for (int y = 0; y < H; ++y) {
    const uint8_t* p = rgb.ptr<uint8_t>(y);
    const uint8_t* m = mask.ptr<uint8_t>(y);
    uint8_t* of = obs_of + static_cast<size_t>(y) * row;
    uint8_t* sm = obs_sam + static_cast<size_t>(y) * row;
    std::copy(p, p + row, of);
    for (int x = 0; x < W; ++x) {  // apply_mask: mask * rgb
      const uint8_t k = m[x] ? 0xff : 0;
      sm[3 * x] = p[3 * x] & k;
      sm[3 * x + 1] = p[3 * x + 1] & k;
      sm[3 * x + 2] = p[3 * x + 2] & k;
    }
  }
}

cv::Mat FlowPipeline::motion_rgb(const cv::Mat& r0, const cv::Mat& r1, const cv::Mat& gt_flow,
                                 cv::Size stored) {
  return colour_motion(settings_, estimate(r0, r1, gt_flow), stored);
}

std::vector<MaskResult> FlowPipeline::masks(const data::Trajectory& tr) const {
  check_trajectory_shapes(tr);
  if (mask_.kind == MaskSpec::Kind::kGroundTruth && tr.gt_mask.empty())
    throw std::invalid_argument("mask 'gt' needs gt_mask, which the trajectory lacks");
  const bool needs_frames = settings_.estimator != "oracle";
  const ComputeFrames frames(tr, needs_frames ? settings_.scale : 1);
  std::vector<MaskResult> out;
  out.reserve(static_cast<size_t>(tr.T));
  for (int t = 0; t < tr.T; ++t) out.push_back(step_mask(mask_, tr, frames, t));
  return out;
}

void FlowPipeline::check(const data::Trajectory& tr) const {
  check_trajectory_shapes(tr);
  if (settings_.estimator == "oracle" && tr.gt_flow.empty())
    throw std::invalid_argument("estimator 'oracle' needs gt_flow, which the trajectory lacks");
  if (mask_.kind == MaskSpec::Kind::kGroundTruth && tr.gt_mask.empty())
    throw std::invalid_argument("mask 'gt' needs gt_mask, which the trajectory lacks");
}

TrajectoryFlow FlowPipeline::run(const data::Trajectory& tr, const RenderFrame& render,
                                 const std::vector<MaskResult>* masks) {
  check(tr);
  const size_t frame = static_cast<size_t>(tr.H) * static_cast<size_t>(tr.W) * 3;
  TrajectoryFlow out;
  out.obs_of.assign(static_cast<size_t>(tr.T) * frame, 0);
  out.obs_sam.assign(static_cast<size_t>(tr.T) * frame, 0);
  out.mask_nums.assign(static_cast<size_t>(tr.T), 0);
  const cv::Size stored(tr.W, tr.H);
  const bool needs_frames = settings_.estimator != "oracle";
  const ComputeFrames frames(tr, needs_frames ? settings_.scale : 1, render);
  auto compute_frame = [&](int t) -> cv::Mat { return needs_frames ? frames.frame(t) : cv::Mat(); };
  const bool render_masks =
      needs_frames && frames.real_renders() && mask_.kind == MaskSpec::Kind::kColour;
  if (masks && masks->size() != static_cast<size_t>(tr.T))
    throw std::invalid_argument("FlowPipeline::run: masks must have one entry per step");
  cv::Mat next = compute_frame(0);
  for (int t = 0; t < tr.T; ++t) {
    const cv::Mat o = obs_view(tr, t);
    const MaskResult m = masks          ? (*masks)[static_cast<size_t>(t)]
                         : render_masks ? compute_mask_render(mask_, next, stored)
                                        : compute_mask(mask_, o, gt_mask_view(tr, t));
    out.mask_nums[static_cast<size_t>(t)] = m.components;
    if (t + 1 == tr.T) break;  // last frame: zero motion, already black
    const cv::Mat cur = next;
    next = compute_frame(t + 1);
    colour_step(settings_, estimate(cur, next, gt_flow_view(tr, t)), m.mask, tr.H, tr.W,
                out.obs_of.data() + static_cast<size_t>(t) * frame,
                out.obs_sam.data() + static_cast<size_t>(t) * frame);
  }
  return out;
}

}  // namespace laof::flow
