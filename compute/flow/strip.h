#pragma once
// A PNG strip for a person to look at, like the paper's Fig. 4: one column per step t, rows
//   frame      o_t
//   flow       obs_of[t]   (global flow RGB)
//   masked     obs_sam[t]  (object-centric flow RGB)
//   gt flow    flow_to_rgb(gt_flow[t], sigma) at the stored size   (when the data has it)
//   gt mask    gt_mask[t] as white on black                        (when the data has it)
// Each tile is enlarged `zoom` times with nearest-neighbour so pixels stay visible; a label
// column on the left names the rows; tiles are separated by 2 px grey lines.
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "data/trajectory.h"
#include "flow/pipeline.h"

namespace laof::flow {

struct StripRow {
  std::string label;
  std::vector<cv::Mat> tiles;  // CV_8UC3 RGB, all the same size
};

// Composes rows into one RGB image. Throws std::invalid_argument on empty rows or mixed sizes.
cv::Mat compose_strip(const std::vector<StripRow>& rows, int zoom);

// The rows above for steps [t0, t0 + n) of a trajectory (clipped to T).
std::vector<StripRow> trajectory_rows(const data::Trajectory& tr, const TrajectoryFlow& flow,
                                      int t0, int n, double sigma);

// Writes an RGB image as PNG: to PATH.tmp.<pid>, then renamed to PATH. Throws
// std::runtime_error naming the path on failure.
void write_png(const cv::Mat& rgb, const std::string& path);

}  // namespace laof::flow
