#include "data/action_count.h"

#include <stdexcept>

namespace laof::data {

ActionCount resolve_action_count(int explicit_count, const Manifest& m, int task_actions,
                                 int64_t max_label) {
  if (explicit_count > 0) return {explicit_count, "model.num_actions"};
  if (m.num_actions > 0) return {m.num_actions, "the dataset's num_actions"};
  if (task_actions > 0) return {task_actions, "task " + m.env};
  if (max_label < 0) throw std::runtime_error("no discrete labels to count the actions from");
  if (max_label >= 1000000)
    throw std::runtime_error("the largest label is " + std::to_string(max_label) +
                             ", too large for an action id (set model.num_actions)");
  return {static_cast<int>(max_label + 1), "the largest label + 1"};
}

void check_labels(const std::vector<int64_t>& ta, const ActionCount& c, const std::string& path,
                  const std::string& group) {
  for (size_t i = 0; i < ta.size(); ++i)
    if (ta[i] < 0 || ta[i] >= c.count)
      throw std::runtime_error(path + ": group '" + group + "', field 'ta', index " +
                               std::to_string(i) + ": action " + std::to_string(ta[i]) +
                               " outside 0.." + std::to_string(c.count - 1) + " (" +
                               std::to_string(c.count) + " actions: " + c.source + ")");
}

}  // namespace laof::data
