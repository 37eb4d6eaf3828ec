#pragma once
// Flow quality against ground truth, at the stored size.
//
// For an estimate f = (u, v) and the truth g = (ug, vg) at a pixel:
//   end-point error  EPE = sqrt((u - ug)^2 + (v - vg)^2)                        (pixels)
//   angular error    AE  = acos((u ug + v vg + 1) / sqrt((u^2 + v^2 + 1)(ug^2 + vg^2 + 1)))
//                    in degrees (Barron, Fleet, Beauchemin 1994: the angle between the
//                    space-time vectors (u, v, 1) and (ug, vg, 1); defined for zero flow).
// Both are averaged over all pixels and over the agent's pixels (gt_mask at t != 0).
// A flow estimated at the render size is first brought to the stored size by
// flow_to_size: cv::resize with INTER_AREA (box average for integer factors) and the vectors
// scaled by stored / render per axis.
#include <cstdint>
#include <opencv2/core.hpp>

namespace laof::flow {

// CV_32FC2 flow -> the same motion at `size` (see above). Returns the input when sizes match.
cv::Mat flow_to_size(const cv::Mat& flow, cv::Size size);

struct FlowErrors {
  double epe_all = 0, ae_all = 0;      // sums over all pixels
  double epe_agent = 0, ae_agent = 0;  // sums over agent pixels
  int64_t n_all = 0, n_agent = 0;      // pixel counts
  int64_t frames = 0;

  // est, gt: CV_32FC2 of the same size; agent: CV_8UC1 of that size or empty (no agent sums).
  void add(const cv::Mat& est, const cv::Mat& gt, const cv::Mat& agent);
  void merge(const FlowErrors& o);

  double mean_epe_all() const { return n_all ? epe_all / static_cast<double>(n_all) : 0.0; }
  double mean_ae_all() const { return n_all ? ae_all / static_cast<double>(n_all) : 0.0; }
  double mean_epe_agent() const { return n_agent ? epe_agent / static_cast<double>(n_agent) : 0.0; }
  double mean_ae_agent() const { return n_agent ? ae_agent / static_cast<double>(n_agent) : 0.0; }
};

// Mean EPE over all pixels of two same-size CV_32FC2 flows (a convenience for tests).
double mean_epe(const cv::Mat& est, const cv::Mat& gt);

}  // namespace laof::flow
