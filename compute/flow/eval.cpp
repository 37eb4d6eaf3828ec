#include "flow/eval.h"

#include <chrono>
#include <cstdio>
#include <stdexcept>

namespace laof::flow {

void evaluate_trajectory(Estimator& est, const data::Trajectory& tr, int scale, EvalResult& result,
                         const RenderFrame& render) {
  check_trajectory_shapes(tr);
  result.has_flow = est.output() == Output::kFlow;
  if (result.has_flow && tr.gt_flow.empty())
    throw std::invalid_argument("flow eval needs gt_flow, which the trajectory lacks");
  const cv::Size stored(tr.W, tr.H);
  const ComputeFrames frames(tr, scale, render);
  auto frame = [&](int t) { return frames.frame(t); };
  cv::Mat next = frame(0);
  result.compute_size = frames.size();
  for (int t = 0; t + 1 < tr.T; ++t) {
    const cv::Mat cur = next;
    next = frame(t + 1);
    const MotionInput in{cur, next, gt_flow_view(tr, t)};
    const auto t0 = std::chrono::steady_clock::now();
    const cv::Mat out = est.estimate(in);
    result.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++result.steps;
    if (result.has_flow)
      result.errors.add(flow_to_size(out, stored), gt_flow_view(tr, t), gt_mask_view(tr, t));
  }
}

std::string format_eval_table(const std::vector<EvalResult>& rows) {
  std::string s;
  char line[256];
  std::snprintf(line, sizeof line, "%-14s %9s %9s %9s %8s %8s %10s %7s\n", "estimator", "computed",
                "EPE_all", "EPE_agent", "AE_all", "AE_agent", "frames/s", "steps");
  s += line;
  for (const EvalResult& r : rows) {
    const std::string size =
        std::to_string(r.compute_size.width) + "x" + std::to_string(r.compute_size.height);
    if (r.has_flow)
      std::snprintf(line, sizeof line, "%-14s %9s %9.3f %9.3f %8.2f %8.2f %10.1f %7lld\n",
                    r.estimator.c_str(), size.c_str(), r.errors.mean_epe_all(),
                    r.errors.mean_epe_agent(), r.errors.mean_ae_all(), r.errors.mean_ae_agent(),
                    r.fps(), static_cast<long long>(r.steps));
    else
      std::snprintf(line, sizeof line, "%-14s %9s %9s %9s %8s %8s %10.1f %7lld\n",
                    r.estimator.c_str(), size.c_str(), "n/a", "n/a", "n/a", "n/a", r.fps(),
                    static_cast<long long>(r.steps));
    s += line;
  }
  return s;
}

}  // namespace laof::flow
