#pragma once
// Training jobs across workers (stage 1). Per optimizer step:
//   1. tasks step*n + s for the job's n micro-shards; each worker gets an Assign and the
//      current parameters | buffers (chunked) on its own partition;
//   2. workers return grads | stats (chunked) and metrics per shard;
//   3. when every shard is in: shard-ordered reduction (ShardReducer), Trainer::apply,
//      checkpoint every `checkpoint_every` steps (journalled).
// Results are bitwise those of a single-process Trainer with the same spec. With sync_every
// K > 1 (local SGD, methods/trainer.h) a batch is a round of K steps: the task index is
// round * micro_shards + shard, workers get the round's state (params | buffers | AdamW
// moments) and return their replica's final state, and the coordinator averages them in
// shard order (Trainer::apply_round).
//
// With reduce_ranges R > 1 (the sharded reduction, issue 14; coordinator/range_owners.h) the
// coordinator is out of the data path: workers get only the buffers from it and the
// parameters from the ranges' owners, and return only statistics and metrics to it; the
// step ends when every range's sum of squares is in too (batch_ready), and applying it is
// Trainer::apply_elsewhere here plus apply_ranges to the owners. Checkpoints and the result
// take the owners' states (sent at checkpoint steps and at the end). A lost owner rolls the
// job back to its last checkpoint (or the initial state) and gives the ranges out anew: every
// step is deterministic, so the bits are those of an uninterrupted run.
#include <chrono>
#include <map>
#include <memory>
#include <set>
#include <string>

#include "coordinator/job_driver.h"
#include "coordinator/journal.h"
#include "coordinator/range_owners.h"
#include "coordinator/sharded_step.h"
#include "io/run_log.h"
#include "jobs/job_spec.h"
#include "nn/checkpoint.h"

namespace laof::service {

class TrainingDriver : public JobDriver {
 public:
  // Resumes from the journal's last checkpoint (if any); job_dir holds the checkpoints.
  TrainingDriver(const proto::JobSpec& spec, const std::string& spec_text,
                 const std::string& job_id, const std::string& job_dir, const JournalState& j,
                 Journal& journal);
  TaskKind task_kind() const override { return TaskKind::kTrainShard; }
  std::string stage() const override { return "stage1"; }
  int64_t total() const override { return run_->setup.steps; }
  int64_t progress() const override { return run_->trainer.steps_done(); }
  bool finished() const override { return progress() >= total() && (!ranged_ || final_in_); }
  bool stepwise() const override { return true; }
  std::vector<int64_t> next_batch() override;
  void dispatch(const std::string& worker, const std::vector<int64_t>& tasks, Outbox& out) override;
  int64_t on_chunk(const ChunkView& c) override;
  bool batch_ready() const override { return !ranged_ || owners_.sums_complete(); }
  std::vector<std::string> awaiting_from() const override { return owners_.missing_sums(); }
  void batch_done(Outbox& out) override;
  std::vector<std::string> prepare(const std::vector<std::string>& workers, Outbox& out) override;
  bool worker_lost(const std::string& worker) override;
  void end(Outbox& out) override;
  JobResultMsg finish() override;
  proto::JobDetails details() const override;
  float loss() const override { return last_loss_; }
  double samples_per_unit() const override { return run_->setup.train.batch_size; }
  std::string batch_record() const override;
  int64_t resumed_from() const { return resumed_from_; }

 private:
  // What a checkpoint holds: parameters, buffers, optimizer state and the steps done.
  nn::TrainingState training_state() const;
  void write_checkpoint(int64_t done);
  // Parameters, buffers, optimizer and steps from checkpoint_file_, which must hold
  // checkpoint_step_ steps with optimizer state (throws naming the file).
  void restore_checkpoint();
  // The sharded reduction: an owner's state report is complete (install it; checkpoint or
  // final), and the rollback after a lost owner.
  void take_owner_state();
  void roll_back();

  std::string job_id_, dir_, spec_text_;
  Journal& journal_;
  std::unique_ptr<jobs::TrainingRun> run_;
  std::unique_ptr<io::RunLog> log_;  // job_dir/metrics.jsonl + TensorBoard events, appended
  int n_shards_ = 0;
  int64_t n_params_ = 0, n_buffers_ = 0, n_stats_ = 0;
  ShardedStep batch_;
  int64_t step_ = -1;  // first step of the current batch
  // Local SGD (sync_every > 1): a batch is a round; every replica starts from state_.
  bool local_ = false;
  std::vector<float> state_;
  float last_loss_ = 0.f;
  int64_t resumed_from_ = 0;
  // The last checkpoint written or found in the journal (the rollback's target; 0: none).
  int64_t checkpoint_step_ = 0;
  std::string checkpoint_file_;
  // The sharded reduction (reduce_ranges > 1).
  bool ranged_ = false;
  RangeOwners owners_;
  bool final_in_ = false;   // the owners' state after the last step is in
  bool roll_back_ = false;  // an owner was lost: roll back before the next batch
  int64_t rollbacks_ = 0;
  std::vector<std::string> last_owners_;  // of the last epoch given out
  std::set<std::string> workers_used_;
  // Timing (steps after the first of this run).
  std::chrono::steady_clock::time_point step_start_;
  double step_s_ = 0, aggregate_s_ = 0, send_s_ = 0, sync_s_ = 0, sync_bytes_ = 0,
         checkpoint_s_ = 0;
  int64_t timed_steps_ = 0, sync_samples_ = 0;
  std::vector<double> sync_rates_;  // MB/s of each parameter transfer (timed steps)
  // Tensor payload the coordinator wrote (parameters) and read (result chunks) for this job,
  // all steps of this run; the shards' compute time as the workers measured it.
  uint64_t bytes_out_ = 0, bytes_in_ = 0;
  double compute_ms_ = 0;
  int64_t computed_ = 0;
};

}  // namespace laof::service
