#pragma once
// PPO jobs (proto PpoJob, issue 15 item 5) across the pool. The coordinator holds the learner
// (jobs/ppo_job.h PpoJobRun: parameters, AdamW, the environment copies' states, the samples,
// the logs) and runs the job as a sequence of batches ("units", numbered from 0; the tasks of
// unit u are u * kPpoStride + k, transport/task_ids.h):
//   evaluation  one ppo_eval task per greedy evaluation group (16 episodes): parameters in,
//               the group's returns, successes and steps back (metrics)
//   rollouts    one ppo_rollout task per rollout group of 16 environment copies: parameters
//               and each copy's state (episode and the actions of its episode so far, replayed
//               by the worker from the episode's seed) in, the group's samples back
//               (jobs::PpoGroupSamples flat)
//   updates     epochs x minibatches batches of micro_shards ppo_shard tasks: parameters and
//               the shard's slice of the minibatch in, its gradient back; the coordinator sums
//               them in shard order (ShardedStep) and applies clipping and AdamW
// Every input is chosen by the coordinator before a batch is sent and every result is a pure
// function of it, so a task sent again (a lost or late worker) returns the same bits and the
// job's parameters, logs and summary are bitwise those of `laof train` with the same spec,
// whatever the number of workers (tests: ClusterPpo.*). Outputs: ppo.training.out_dir when set
// (absolute), else the job's directory in the state directory.
// Resuming: after every iteration the learner's state goes to the job directory
// (ppo-<iterations>.safetensors and .state.textproto, jobs::PpoJobRun::save; the previous
// one is removed) and the journal records "checkpoint <iterations> ppo-<iterations>"; a
// coordinator restarted during the job goes on from there, bitwise (metrics.jsonl is cut back
// to its length at the checkpoint; TensorBoard gets a second events file that repeats the
// iterations after it).
#include <chrono>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "coordinator/job_driver.h"
#include "coordinator/journal.h"
#include "coordinator/sharded_step.h"
#include "jobs/ppo_job.h"

namespace laof::service {

// Where a PPO job writes: ppo.training.out_dir, or `job_dir` when it is empty.
std::string ppo_out_dir(const proto::JobSpec& spec, const std::string& job_dir);

class PpoDriver : public JobDriver {
 public:
  // Throws std::invalid_argument / std::runtime_error when the job cannot start (invalid
  // spec, no dataset, a policy checkpoint that does not load).
  PpoDriver(const proto::JobSpec& spec, const std::string& spec_text, const std::string& job_id,
            const std::string& job_dir, const JournalState& j, Journal& journal);
  TaskKind task_kind() const override { return kind_; }
  std::string stage() const override;
  int64_t total() const override { return run_->iterations(); }
  int64_t progress() const override { return run_->ppo().iterations_done(); }
  bool finished() const override { return run_->finished(); }
  bool stepwise() const override { return true; }  // tasks write nothing: late ones are resent
  std::vector<int64_t> next_batch() override;
  void dispatch(const std::string& worker, const std::vector<int64_t>& tasks, Outbox& out) override;
  int64_t on_chunk(const ChunkView& c) override;
  void batch_done(Outbox& out) override;
  JobResultMsg finish() override;
  proto::JobDetails details() const override;
  float loss() const override { return last_loss_; }
  double samples_per_unit() const override {
    return static_cast<double>(run_->ppo().samples_per_iteration());
  }
  std::string batch_record() const override;

 private:
  using Clock = std::chrono::steady_clock;
  // An evaluation or rollout task's result being assembled.
  int64_t assemble(const ChunkView& c);

  std::string job_id_, spec_text_, dir_, out_dir_;
  Journal& journal_;
  int64_t checkpoint_ = 0, resumed_from_ = 0;  // iterations of the last checkpoint, of the resume
  std::unique_ptr<jobs::PpoJobRun> run_;
  TaskKind kind_ = TaskKind::kPpoEval;
  int64_t unit_ = -1;
  bool rolled_out_ = false;       // this iteration's samples are in
  bool iteration_ended_ = false;  // the last batch ended an iteration (for the journal)
  std::vector<int64_t> tasks_;    // of the current unit
  std::set<int64_t> attempts_;
  std::map<std::pair<int64_t, int64_t>, TensorAssembly> assembling_;  // (task, attempt)
  std::map<int, jobs::PpoGroupSamples> rollouts_;  // by group, read and checked on arrival
  std::map<int, jobs::RolloutGroupResult> evals_;
  std::vector<std::vector<float>> slices_;  // the current update's micro-shard inputs
  ShardedStep batch_;
  float last_loss_ = 0.f;
  std::set<std::string> workers_used_;
  Clock::time_point started_ = Clock::now(), unit_start_;
  double rollout_s_ = 0, update_s_ = 0, eval_s_ = 0;
};

}  // namespace laof::service
