#pragma once
// Evaluation jobs (proto EvaluationJob): the probe and stages 2-3 of a training spec from its
// stage-1 checkpoint, as two phases:
//   stage 2  distill.steps data-parallel steps of the latent policy ("distill_shard" tasks
//            step * n + s for the spec's n micro-shards): each worker gets an Assign and the
//            policy's parameters (chunked), reads the frozen IDM from evaluation.checkpoint
//            (a shared path) and returns the gradient of its shards (jobs::Distiller::
//            shard_gradient); the coordinator reduces them in shard order and applies the
//            step (Distiller::apply). Checkpoints (with AdamW state) every checkpoint_every
//            steps and after the last go to the job directory and the journal; the policy
//            goes to out_dir/policy.safetensors.
//   stage 3  one "evaluate" task on one worker: jobs::run_training_job with the stage-1
//            checkpoint and that policy (final probe, distillation test MSE, action decoder)
//            without its rollouts (RunOptions::remote_rollouts: the decoders go to out_dir),
//            writing out_dir; then one "evaluate_rollout" task per decoder input and group of
//            16 episodes (task input * kRolloutStride + group), spread over the workers, each
//            returning its episodes' returns and successes; the coordinator summarises them
//            (jobs::summarise_rollouts, in group order) into out_dir/summary.textproto with the
//            stage-2 figures it measured (distill_loss, distill_seconds).
// The policy, and so the whole summary, is bitwise that of `laof train --from-checkpoint`
// with the same spec, whatever the number of workers.
#include <chrono>
#include <map>
#include <memory>
#include <set>
#include <string>

#include "coordinator/job_driver.h"
#include "coordinator/journal.h"
#include "coordinator/sharded_step.h"
#include "coordinator/task_drivers.h"
#include "io/run_log.h"
#include "jobs/job_spec.h"
#include "jobs/latent_policy.h"
#include "jobs/rollout.h"
#include "jobs/tail_mean.h"
#include "transport/task_ids.h"

namespace laof::service {

class EvaluationDriver : public JobDriver {
 public:
  // Throws std::invalid_argument / std::runtime_error when the job cannot start (invalid
  // spec, missing or mismatched checkpoint, no dataset).
  EvaluationDriver(const proto::JobSpec& spec, const std::string& spec_text,
                   const std::string& job_id, const std::string& job_dir, const JournalState& j,
                   Journal& journal);
  TaskKind task_kind() const override;
  std::string stage() const override { return distilling() ? "stage2" : "stage3"; }
  int64_t total() const override { return steps_ + 1; }
  int64_t progress() const override { return dist_->steps_done() + evaluate_.progress(); }
  bool finished() const override { return evaluate_.finished(); }
  bool stepwise() const override { return distilling(); }
  std::vector<int64_t> next_batch() override;
  void dispatch(const std::string& worker, const std::vector<int64_t>& tasks, Outbox& out) override;
  int64_t on_chunk(const ChunkView& c) override;
  void batch_done(Outbox& out) override;
  JobResultMsg finish() override;
  proto::JobDetails details() const override;
  float loss() const override { return last_loss_; }
  double samples_per_unit() const override { return batch_size_; }
  std::string batch_record() const override;

 private:
  bool distilling() const { return dist_->steps_done() < steps_; }
  void save(const std::string& path, bool with_optimizer) const;

  proto::JobSpec spec_;
  std::string job_id_, dir_, spec_text_;
  Journal& journal_;
  std::unique_ptr<jobs::TrainingRun> run_;  // the frozen stage-1 model and the data
  std::unique_ptr<jobs::Distiller> dist_;
  PhasedDriver evaluate_;  // the one "evaluate" task, then the rollout groups
  // Rollout groups received, by (input, group); a restarted coordinator runs them again (their
  // results are not journalled).
  std::map<std::pair<int, int>, jobs::RolloutGroupResult> rollouts_;
  std::unique_ptr<io::RunLog> log_;
  int64_t steps_ = 0;
  int n_shards_ = 0;
  double batch_size_ = 0;
  ShardedStep batch_;
  bool in_stage3_ = false;
  bool score_test_ = false;  // the test set of the stage-2 curve is prepared (test windows exist)
  float last_loss_ = 0.f;
  jobs::TailMean loss_tail_{0};  // distill_loss, as `laof train` reports it
  int64_t resumed_from_ = 0, timed_steps_ = 0;
  std::set<std::string> workers_used_;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now(), step_start_;
  double distill_s_ = 0, step_s_ = 0, aggregate_s_ = 0;
};

}  // namespace laof::service
