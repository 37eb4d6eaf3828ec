#pragma once
// One data-parallel optimizer step as seen by the coordinator, shared by stage 1 (the
// TrainingDriver) and stage 2 (distillation in the EvaluationDriver): the step's tasks
// step * n + s for its n micro-shards, the checks every result chunk must pass (this step,
// one of its tasks, a known attempt, the expected size and metrics), assembly of the chunked
// results, and their shard-ordered reduction (ShardReducer: bitwise nn::run_shards).
// A result tensor is grads | stats; its metrics are the method's n_metrics scalars; its
// timing fields (TensorChunk.params_transfer_s and compute_ms) the parameter transfer time
// in seconds as the worker measured it on its own clock (from the assignment's arrival to the
// last parameter chunk's; 0: unknown) and the compute time (ms). Timings that cross hosts are
// never differences of two hosts' clocks.
#include <chrono>
#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "coordinator/job_driver.h"
#include "transport/reducer.h"
#include "transport/wire.h"

namespace laof::service {

// The journal line of a completed step ("step <steps done> <loss>").
std::string step_record(int64_t steps_done, float loss);

// An assignment of `tasks` of step `step` with a fresh attempt from `out` (not sent), and the
// tensor that follows one (task -1: `parts` concatenated, chunked).
AssignMsg assignment(Outbox& out, const std::string& job_id, const std::string& worker,
                     TaskKind kind, int64_t step, const std::vector<int64_t>& tasks,
                     const std::string& spec_text, uint64_t param_floats, uint64_t buffer_floats);
void send_assigned_tensor(Outbox& out, const AssignMsg& a,
                          const std::vector<std::pair<const float*, uint64_t>>& parts);

class ShardedStep {
 public:
  using Clock = std::chrono::steady_clock;
  ShardedStep() = default;
  // stride: the tasks of step `step` are step * stride + s (0: stride n_shards, the
  // training ids of transport/task_ids.h; PPO numbers tasks with a wider stride).
  ShardedStep(int n_shards, int64_t n_grads, int64_t n_stats, size_t n_metrics, int64_t stride = 0);

  // Starts step `step` (forgetting the previous one); returns its tasks.
  std::vector<int64_t> begin(int64_t step);
  // Sends `worker` its tasks of this step: an Assign (kind, spec text, the sizes of the
  // parameter tensor) and the tensor itself (`parts` concatenated, chunked), and records the
  // attempt.
  // With a sharded reduction the Assign also names the ownership epoch and the ranges' owners,
  // and `parts` are the buffers alone (nothing is sent when they are empty).
  void send(Outbox& out, const std::string& job_id, const std::string& worker, TaskKind kind,
            const std::vector<int64_t>& tasks, const std::string& spec_text, uint64_t param_floats,
            uint64_t buffer_floats, const std::vector<std::pair<const float*, uint64_t>>& parts,
            int64_t epoch = 0, const std::vector<std::string>* owners = nullptr);

  struct Complete {
    int64_t task = -1;        // -1: nothing completed by this chunk (or a duplicate shard)
    double transfer_s = 0.0;  // parameters' transfer, worker's clock (0 when unknown)
    double compute_ms = 0.0;  // the shard's compute time as the worker measured it (0: unknown)
  };
  // One result chunk. Throws TaskFailed (job_driver.h) for a worker's error report and
  // std::runtime_error naming the problem for a chunk that does not belong to this step.
  Complete on_chunk(const ChunkView& c);
  // The shard-ordered sum; requires every shard.
  nn::ShardBuffers& reduce() { return reducer_.reduce(); }
  int64_t step() const { return step_; }
  int shards() const { return n_; }

 private:
  int n_ = 0;
  int64_t stride_ = 0;
  int64_t n_grads_ = 0, n_stats_ = 0;
  size_t n_metrics_ = 0;
  ShardReducer reducer_;
  std::map<std::pair<int64_t, int64_t>, TensorAssembly> assembling_;  // (task, attempt)
  std::set<int64_t> attempts_;                                        // attempts sent
  int64_t step_ = -1;
};

}  // namespace laof::service
