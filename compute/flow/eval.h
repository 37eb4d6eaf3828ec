#pragma once
// Flow quality of an estimator against the ground truth (gt_flow, gt_mask) of trajectories.
//
// For every step t in [0, T-1) of a trajectory: estimate the flow from the compute frames
// (ComputeFrames: a caller's renders, the stored obs_render, or stored frames upsampled by
// `scale`; 0 = auto), bring it to the stored size
// (flow_to_size) and accumulate EPE / AE against gt_flow[t] over all pixels and over
// gt_mask[t] (metrics.h). Only the estimator call is timed (grey conversion included, the
// upsampling of frames not): frames/s = steps / seconds in estimate().
// Estimators with RGB output (diff) have no flow: only their speed is measured.
#include <cstdint>
#include <string>
#include <vector>

#include "data/trajectory.h"
#include "flow/estimator.h"
#include "flow/metrics.h"
#include "flow/pipeline.h"

namespace laof::flow {

struct EvalResult {
  std::string estimator;
  int scale = 1;
  cv::Size compute_size;  // the size the flow was computed at (last trajectory's)
  bool has_flow = true;   // false for diff
  FlowErrors errors;      // at the stored size
  int64_t steps = 0;      // estimator calls
  double seconds = 0;     // time inside estimate()
  double fps() const { return seconds > 0 ? static_cast<double>(steps) / seconds : 0.0; }
};

// Accumulates one trajectory into `result` (which names the estimator and scale). Throws
// std::invalid_argument if the trajectory lacks gt_flow (needed for the errors) or if the
// estimator is the oracle and there is no gt_flow.
void evaluate_trajectory(Estimator& est, const data::Trajectory& tr, int scale, EvalResult& result,
                         const RenderFrame& render = {});

// One fixed-width text table, a row per result: estimator, compute size, EPE all, EPE agent,
// AE all, AE agent, frames/s.
std::string format_eval_table(const std::vector<EvalResult>& rows);

}  // namespace laof::flow
