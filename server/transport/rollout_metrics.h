#pragma once
// A group of rollout episodes (jobs/rollout.h RolloutGroupResult) as a task result's metrics:
// {steps, the episodes' returns..., their success flags (0 / 1)...}, 1 + 2 * count values
// (at most 33 for a group of 16: within kMaxMetrics). Used by PPO's evaluation tasks and by
// evaluation jobs' rollout tasks.
#include <stdexcept>
#include <string>
#include <vector>

#include "jobs/rollout.h"

namespace laof::service {

inline std::vector<double> rollout_group_metrics(const jobs::RolloutGroupResult& r) {
  std::vector<double> m = {static_cast<double>(r.steps)};
  m.insert(m.end(), r.returns.begin(), r.returns.end());
  for (int s : r.successes) m.push_back(s);
  return m;
}

// Throws std::runtime_error naming `what` for another count or a flag other than 0 / 1.
inline jobs::RolloutGroupResult rollout_group_from_metrics(const std::vector<double>& m, int count,
                                                           const std::string& what) {
  if (m.size() != static_cast<size_t>(1 + 2 * count))
    throw std::runtime_error(what + ": " + std::to_string(m.size()) + " metrics, expected " +
                             std::to_string(1 + 2 * count));
  jobs::RolloutGroupResult r;
  r.steps = static_cast<int64_t>(m[0]);
  for (int i = 0; i < count; ++i) {
    r.returns.push_back(m[static_cast<size_t>(1 + i)]);
    const double s = m[static_cast<size_t>(1 + count + i)];
    if (s != 0.0 && s != 1.0)
      throw std::runtime_error(what + ": success flag " + std::to_string(s));
    r.successes.push_back(static_cast<int>(s));
  }
  return r;
}

}  // namespace laof::service
