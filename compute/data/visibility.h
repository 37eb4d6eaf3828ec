#pragma once
// Action visibility: how often the agent's motion shows in the stored frames.
//
// Over the windows (o_t, o_t+1) of a trajectory (0 <= t <= T-2, done[t] = 0, as training
// windows, window_reader.h), with the ground truth at the stored size (gt_mask, gt_flow):
//   moving(t)   some pixel p of the agent in o_t (gt_mask[t](p) = 1) has a non-zero ground-truth
//               flow (gt_flow[t](p) != (0, 0)): the rendered agent moves from t to t+1 (the
//               renderer rounds poses to whole render pixels, envs/render.h, so a move below
//               one render pixel has zero flow and is not "moving" either);
//   visible(t)  some such pixel p (agent, non-zero flow) has another colour in o_t+1 than in
//               o_t (any channel of obs differs): the motion changes a stored pixel the agent
//               covers. A sub-pixel move that rounding or area averaging hides is not visible.
// action visibility = visible windows / windows. The agent's own motion only: with zero flow
// at the agent (e.g. noop against a wall) a window is never visible, whatever else changes;
// colour changes (lighting, flicker) at a moving agent's pixels do count.
#include <cstdint>
#include <vector>

#include "data/trajectory.h"

namespace laof::data {

struct Visibility {
  int64_t windows = 0, moving = 0, visible = 0;
  // Discrete actions: the same per action a_t (index = action id), as long as the largest id.
  std::vector<int64_t> windows_by_action, visible_by_action;
  void add(const Visibility& o);
  double fraction() const { return windows ? static_cast<double>(visible) / windows : 0.0; }
};

// Needs obs, done, gt_mask and gt_flow (ta for the per-action counts); throws
// std::invalid_argument naming `where` and the missing field.
Visibility action_visibility(const Trajectory& t, const std::string& where);

}  // namespace laof::data
