#include "data/visibility.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace laof::data {

void Visibility::add(const Visibility& o) {
  windows += o.windows;
  moving += o.moving;
  visible += o.visible;
  auto sum = [](std::vector<int64_t>& a, const std::vector<int64_t>& b) {
    if (a.size() < b.size()) a.resize(b.size(), 0);
    for (size_t i = 0; i < b.size(); ++i) a[i] += b[i];
  };
  sum(windows_by_action, o.windows_by_action);
  sum(visible_by_action, o.visible_by_action);
}

Visibility action_visibility(const Trajectory& t, const std::string& where) {
  const size_t T = static_cast<size_t>(t.T), hw = static_cast<size_t>(t.H) * t.W;
  auto need = [&](bool ok, const char* field) {
    if (!ok)
      throw std::invalid_argument(where + ", field '" + field +
                                  "': missing (action visibility needs the ground truth)");
  };
  need(t.obs.size() == T * hw * 3, "obs");
  need(t.done.size() == T, "done");
  need(t.gt_mask.size() == T * hw, "gt_mask");
  need(t.gt_flow.size() == T * hw * 2, "gt_flow");
  Visibility v;
  const bool by_action = t.ta.size() == T;
  if (by_action && T > 0) {
    const int64_t top = *std::max_element(t.ta.begin(), t.ta.end());
    if (top >= 0 && top < 1000000) {
      v.windows_by_action.assign(static_cast<size_t>(top) + 1, 0);
      v.visible_by_action.assign(static_cast<size_t>(top) + 1, 0);
    }
  }
  for (size_t k = 0; k + 1 < T; ++k) {
    if (t.done[k]) continue;
    const uint8_t* mask = t.gt_mask.data() + k * hw;
    const float* flow = t.gt_flow.data() + k * hw * 2;
    const uint8_t* o0 = t.obs.data() + k * hw * 3;
    const uint8_t* o1 = o0 + hw * 3;
    bool moving = false, visible = false;
    for (size_t p = 0; p < hw && !visible; ++p) {
      if (!mask[p] || (flow[2 * p] == 0.f && flow[2 * p + 1] == 0.f)) continue;
      moving = true;
      visible = o0[3 * p] != o1[3 * p] || o0[3 * p + 1] != o1[3 * p + 1] ||
                o0[3 * p + 2] != o1[3 * p + 2];
    }
    ++v.windows;
    v.moving += moving;
    v.visible += visible;
    if (by_action && t.ta[k] >= 0 && static_cast<size_t>(t.ta[k]) < v.windows_by_action.size()) {
      ++v.windows_by_action[static_cast<size_t>(t.ta[k])];
      v.visible_by_action[static_cast<size_t>(t.ta[k])] += visible;
    }
  }
  return v;
}

}  // namespace laof::data
