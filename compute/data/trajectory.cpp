// validate() of the data contract (trajectory.h).
#include "data/trajectory.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace laof::data {

// ---------------------------------------------------------------- validate

void validate(const Trajectory& t, const std::string& where) {
  auto bad = [&](const std::string& field, const std::string& what) {
    throw std::invalid_argument(where + ": field '" + field + "': " + what);
  };
  const auto T = static_cast<size_t>(t.T), HW = static_cast<size_t>(t.H) * static_cast<size_t>(t.W);
  if (t.T < 1) bad("obs", "a trajectory needs T >= 1 (T = " + std::to_string(t.T) + ")");
  if (t.H < 1 || t.W < 1) bad("obs", "frame size must be positive");
  auto need = [&](const std::string& field, size_t have, size_t want, bool optional) {
    if (optional && have == 0) return;
    if (have != want)
      bad(field,
          "holds " + std::to_string(have) + " values, its shape needs " + std::to_string(want));
  };
  need("obs", t.obs.size(), T * HW * 3, false);
  if (t.ta.empty() && t.actions.empty()) bad("ta", "no actions (neither 'ta' nor 'actions')");
  need("ta", t.ta.size(), T, true);
  if (!t.actions.empty() && t.action_dim < 1) bad("actions", "action_dim must be >= 1");
  need("actions", t.actions.size(), T * static_cast<size_t>(std::max(0, t.action_dim)), true);
  need("done", t.done.size(), T, false);
  for (uint8_t d : t.done)
    if (d > 1) bad("done", "values must be 0 or 1");
  need("rewards", t.rewards.size(), T, false);
  need("ep_returns", t.ep_returns.size(), T, true);
  need("gt_mask", t.gt_mask.size(), T * HW, true);
  need("gt_flow", t.gt_flow.size(), T * HW * 2, true);
  need("obs_of", t.obs_of.size(), T * HW * 3, true);
  need("obs_sam", t.obs_sam.size(), T * HW * 3, true);
  need("mask_nums", t.mask_nums.size(), T, true);
  if (!t.obs_render.empty() && t.render_size < 1) bad("obs_render", "render_size must be >= 1");
  need("obs_render", t.obs_render.size(),
       T * static_cast<size_t>(t.render_size) * static_cast<size_t>(t.render_size) * 3, true);
}

}  // namespace laof::data
