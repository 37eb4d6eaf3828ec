#pragma once
// A PpoJob as a sequence of parts, driven by run_ppo_job in one process and by the service's
// PpoDriver across workers (server/coordinator/ppo_driver.h), with the same results:
//   evaluation   decoder.episodes greedy episodes in rollout groups (jobs/rollout.h), before
//                the first iteration, every eval_every iterations and after the last
//   iteration    the learner's parts (jobs/ppo.h Ppo), then record_iteration
// PpoJobRun owns the learner, out_dir/metrics.jsonl and TensorBoard (against environment
// steps), out_dir/spec.textproto, and at the end out_dir/ppo.safetensors and
// out_dir/summary.textproto (PpoSummary).
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "io/run_log.h"
#include "jobs/dataset_batches.h"
#include "jobs/ppo.h"
#include "jobs/rollout.h"
#include "laof/run.pb.h"

namespace laof::jobs {

// What every process of a PPO job builds from its spec: the policy's setup with the dataset's
// action space, the dataset (manifest: environment, knobs, return levels), the PPO settings
// and the environment factory. Throws std::invalid_argument naming the field for a bad spec.
struct PpoContext {
  explicit PpoContext(const proto::JobSpec& spec);
  TrainingSetup setup;
  std::unique_ptr<BatchData> data;
  PpoConfig config;
  PpoEnvFactory make_env;
  int num_actions = 0;
};

// Greedy evaluation group g of a policy with these parameters (what a worker computes).
RolloutGroupResult ppo_eval_group(PpoContext& ctx, const PpoModel& model, const float* params,
                                  int group);

class PpoJobRun {
 public:
  using Progress = std::function<void(const std::string&)>;
  // Builds the learner (loading policy_checkpoint when set), writes spec.textproto.
  PpoJobRun(const proto::JobSpec& spec, const std::string& out_dir, int threads, Progress progress);
  PpoContext& context() { return ctx_; }
  Ppo& ppo() { return *ppo_; }
  // An evaluation is due before the next iteration (or, after the last, the final one).
  bool evaluation_due() const { return eval_due_; }
  int eval_groups() const { return rollout_groups(ctx_.setup); }
  void record_evaluation(const std::vector<RolloutGroupResult>& groups);
  void record_iteration(const PpoIteration& it);
  int64_t iterations() const { return ctx_.config.iterations; }
  bool finished() const { return ppo_->iterations_done() == iterations() && !eval_due_; }
  // Writes ppo.safetensors and summary.textproto; requires finished().
  proto::PpoSummary finish();
  // The whole job here, on `threads` threads.
  void run_here();
  // Between iterations: the state as BASE.safetensors (parameters, AdamW) and
  // BASE.state.textproto (PpoState), both written atomically, the second last. resume()
  // reads them back (throwing std::runtime_error naming the file for a missing, corrupt or
  // mismatched one), cuts metrics.jsonl back to its length at the save and goes on from
  // there bitwise.
  void save(const std::string& base) const;
  void resume(const std::string& base);

 private:
  PpoContext ctx_;
  std::string out_dir_;
  int threads_;
  Progress say_;
  std::unique_ptr<Ppo> ppo_;
  std::unique_ptr<io::RunLog> log_;
  proto::PpoSummary sum_;
  bool eval_due_ = true;
  int evaluations_ = 0;
  double last_sum_ = 0.0;
  int64_t last_n_ = 0;
  double started_s_ = 0.0;
};

}  // namespace laof::jobs
