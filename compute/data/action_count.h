#pragma once
// How many discrete actions a dataset has, and the check that every label fits.
//
// The count is the first of:
//   1. an explicit count (the job spec's model.num_actions), when > 0;
//   2. the dataset's own statement: the manifest's num_actions, or a scanned file's
//      num_actions attribute (Manifest::num_actions);
//   3. the task's action count, when the dataset names a task this project knows (its env);
//   4. the largest label over the dataset + 1 (datasets from elsewhere, e.g. the authors'
//      Procgen files with 15 actions, ids 9-14 doing nothing in most games).
// A label outside [0, count) is an error naming the file, the group and the step index.
#include <cstdint>
#include <string>
#include <vector>

#include "data/dataset.h"

namespace laof::data {

struct ActionCount {
  int count = 0;
  std::string source;  // "model.num_actions", "the dataset's num_actions", "task fish", ...
};

// explicit_count: 0 for none; task_actions: the known task's count, 0 for an unknown task;
// max_label: the largest label over the dataset (-1 when there are none).
ActionCount resolve_action_count(int explicit_count, const Manifest& m, int task_actions,
                                 int64_t max_label);

// Throws std::runtime_error "<path>: group '<g>', field 'ta', index <t>: action <a> outside
// 0..<count-1> (<count> actions: <source>)" for the first label outside the count.
void check_labels(const std::vector<int64_t>& ta, const ActionCount& c, const std::string& path,
                  const std::string& group);

}  // namespace laof::data
