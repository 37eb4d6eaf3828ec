#pragma once
// The task ids of data-parallel steps: step `step` of a job with `n_shards` micro-shards is
// the tasks step * n_shards + shard, shard in [0, n_shards). The one mapping shared by the
// coordinator (ShardedStep: the tasks it assigns and the results it accepts), the workers
// (which shard of which step to compute) and the journal's readers; ids of other task kinds
// are their own (jobs/task_specs.h). Throws std::invalid_argument for n_shards < 1 or a
// negative task.
#include <cstdint>
#include <stdexcept>
#include <string>

namespace laof::service {

struct ShardTask {
  int64_t step = 0;
  int shard = 0;
};

inline void check_shards(int n_shards) {
  if (n_shards < 1)
    throw std::invalid_argument("micro_shards is " + std::to_string(n_shards) + ", must be >= 1");
}

// The task of (step, shard).
inline int64_t shard_task_id(int64_t step, int shard, int n_shards) {
  check_shards(n_shards);
  if (shard < 0 || shard >= n_shards)
    throw std::invalid_argument("shard " + std::to_string(shard) + " outside [0, " +
                                std::to_string(n_shards) + ")");
  return step * n_shards + shard;
}

// The (step, shard) of a task.
inline ShardTask shard_task(int64_t task, int n_shards) {
  check_shards(n_shards);
  if (task < 0) throw std::invalid_argument("task " + std::to_string(task) + " is negative");
  return {task / n_shards, static_cast<int>(task % n_shards)};
}

// The tasks of step `step`: [first, first + n_shards).
inline int64_t first_task_of_step(int64_t step, int n_shards) {
  return shard_task_id(step, 0, n_shards);
}

// PPO jobs (coordinator/ppo_driver.h): unit `unit` of a job (a batch: one greedy evaluation,
// the rollouts of an iteration or one update) has the tasks unit * kPpoStride + k, k the
// evaluation group, rollout group or micro-shard.
inline constexpr int64_t kPpoStride = int64_t{1} << 16;
inline int64_t ppo_task_id(int64_t unit, int k) {
  if (unit < 0 || k < 0 || k >= kPpoStride)
    throw std::invalid_argument("ppo task (" + std::to_string(unit) + ", " + std::to_string(k) +
                                ") out of range");
  return unit * kPpoStride + k;
}
// k of a task of unit `unit`; throws std::invalid_argument for a task of another unit.
inline int ppo_task_index(int64_t task, int64_t unit) {
  if (task < 0 || task / kPpoStride != unit)
    throw std::invalid_argument("task " + std::to_string(task) + " is not in unit " +
                                std::to_string(unit));
  return static_cast<int>(task % kPpoStride);
}

// Evaluation jobs' stage-3 rollouts (coordinator/evaluation_driver.h): task input *
// kRolloutStride + group, input 0 (bc's policy, or the decoder fitted on the IDM's latent) or 1
// (the decoder fitted on pi(o_t)).
inline constexpr int64_t kRolloutStride = int64_t{1} << 16;

// The sharded reduction (reduce_ranges > 1, workers/range_owner.h): a range owner's reports to
// the coordinator on laof_shard_result carry these in TensorChunk.task, the range in `range`.
inline constexpr int64_t kRangeSumTask = -2;    // metrics[0]: the range's sum of squares S_r
inline constexpr int64_t kRangeStateTask = -3;  // params | AdamW m | v after `step` steps

}  // namespace laof::service
