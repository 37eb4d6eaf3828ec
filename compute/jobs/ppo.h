#pragma once
// PPO in the dataset's environment (issue 15 item 5): LAPO's PROCGEN stage 3, fine-tuning the
// stage-2 latent policy with a new action head, and PPO from scratch as its baseline.
//
//   network    the latent policy's IMPALA encoder ("policy") and head ("policy.head":
//              features -> latent D), named as in jobs/latent_policy.h so that a stage-2
//              policy loads by slot name; an action head "ppo.actor" Linear(D -> A) on the
//              latent (initial weights scaled by 0.01: the first policy is near uniform) and a
//              value head "ppo.critic" Linear(features -> 1)
//   iteration  `envs` environment copies, each stepped `horizon` times with actions sampled
//              from softmax(logits) by CounterRng(seed', {iteration, copy, t}). The copies run
//              in fixed groups of kRolloutGroup, each group in lockstep (one batched forward
//              per step), the groups spread over the threads. An episode that ends is reset
//              with the seed hash(seed, copy, episodes that copy has begun).
//              GAE(gamma, lambda) per copy: delta_t = r_t + gamma V(o_t+1) (1 - done_t) -
//              V(o_t), A_t = delta_t + gamma lambda (1 - done_t) A_t+1, bootstrapped with
//              V(o) after the last step; return_t = A_t + V(o_t). An ended episode, terminal
//              or truncated, bootstraps 0.
//              `epochs` passes over the envs*horizon samples in a fresh counter-RNG
//              permutation each, cut into `minibatches`; advantages normalised per minibatch;
//              each minibatch's gradient is the shard-ordered sum of `micro_shards`
//              contiguous slices (nn/shards.h, loss nn/ops/ppo.h), its global norm clipped to
//              max_grad_norm, then AdamW at lr decayed linearly to 0 over the iterations.
//   result     bitwise the same for any thread count.
// Deviations from LAPO's recipe: no value clipping, no reward normalisation, the action head
// reads the latent directly (no hidden layer), and truncation bootstraps 0.
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "jobs/job_spec.h"
#include "jobs/rollout.h"
#include "laof/run.pb.h"
#include "nn/blocks/impala.h"
#include "nn/ops/ppo.h"
#include "nn/optim/adamw.h"
#include "nn/shards.h"

namespace laof::jobs {

// One environment copy as PPO steps it.
class PpoEnv {
 public:
  virtual ~PpoEnv() = default;
  virtual void reset(uint64_t seed) = 0;
  virtual void observe(float* chw) const = 0;  // o_t as [3,S,S], pixels as in training
  struct Step {
    float reward = 0.f;
    bool done = false;  // the episode is over (terminal or truncated): reset before the next
  };
  virtual Step step(int action) = 0;
  virtual double episode_return() const = 0;  // of the current (or just ended) episode
};
using PpoEnvFactory = std::function<std::unique_ptr<PpoEnv>()>;

// A copy of task `env` (envs/tasks.h) with these knobs, ended after max_episode_steps (0: the
// task's own limit). Throws std::invalid_argument for an unknown or continuous task.
PpoEnvFactory task_env_factory(const std::string& env,
                               const std::map<std::string, std::string>& knobs,
                               int max_episode_steps);

// GAE of one copy's T steps (index t): rewards, values V(o_t), done flags, V(o_T) after the
// last step; adv [T] and ret [T] as in the header's formulas.
void gae(const float* reward, const float* value, const char* done, int T, float bootstrap,
         float gamma, float lambda, float* adv, float* ret);

struct PpoConfig {
  int64_t iterations = 1;
  int envs = 32, horizon = 128, epochs = 3, minibatches = 4, micro_shards = 4;
  float lr = 5e-4f, gamma = 0.99f, gae_lambda = 0.95f, max_grad_norm = 0.5f;
  nn::PpoLossConfig loss;
  uint64_t seed = 1;
};

struct PpoNet {
  nn::ParamStore store;
  nn::ImpalaEncoder encoder;
  nn::Linear head, actor, critic;
  PpoNet(const methods::ModelConfig& cfg, int num_actions);
  struct Out {
    nn::Var logits, value;  // [B,A], [B,1]
  };
  Out operator()(nn::Graph& g, nn::Var obs) const;
};

struct PpoIteration {
  int64_t iteration = 0;            // 1-based: iterations done
  int64_t env_steps = 0;            // so far
  float lr = 0.f, grad_norm = 0.f;  // grad_norm: of the last minibatch, before clipping
  nn::PpoLossStats stats;           // mean over the iteration's minibatches
  double loss = 0.0;
  int episodes_ended = 0;
  double mean_episode_return = 0.0;  // of those episodes, NaN if none ended
};

class Ppo {
 public:
  // Throws std::invalid_argument for a config that cannot run (sizes not positive, a batch
  // that does not split into minibatches of micro_shards slices).
  Ppo(const methods::ModelConfig& cfg, int num_actions, const PpoConfig& c, PpoEnvFactory make,
      int threads);
  // Copies every parameter slot of `from` whose name and size this network has (the stage-2
  // policy's encoder and head); returns how many. Throws if `params` is not from's size.
  int load_by_name(const nn::ParamStore& from, const std::vector<float>& params);
  PpoIteration iterate();
  // Action logits of observations [B,3,S,S] (eval mode): the greedy policy's scores.
  nn::Tensor logits(const nn::Tensor& obs) const;
  const std::vector<float>& params() const { return params_; }
  const PpoNet& net() const { return net_; }
  int64_t iterations_done() const { return iteration_; }
  int64_t samples_per_iteration() const { return static_cast<int64_t>(cfg_.envs) * cfg_.horizon; }

 private:
  void collect();  // fills the rollout buffers below with the current policy
  void advantages();
  void update(PpoIteration& out);

  PpoNet net_;
  PpoConfig cfg_;
  int threads_;
  int num_actions_;
  int size_;       // S, the frame size
  int obs_numel_;  // 3*S*S
  std::vector<float> params_;
  nn::AdamW adam_;
  std::vector<nn::ShardBuffers> scratch_;
  std::vector<std::unique_ptr<PpoEnv>> env_;
  std::vector<uint64_t> episodes_begun_;
  int64_t iteration_ = 0;
  // This iteration's samples, index copy * horizon + t.
  std::vector<float> obs_, logp_, value_, reward_, adv_, ret_;
  std::vector<int> action_;
  std::vector<char> done_;
  std::vector<float> bootstrap_;                  // V(o) after the last step, per copy
  std::vector<std::vector<double>> group_ended_;  // returns of the episodes ended, per group
};

// A PpoJob in one process: the initial greedy evaluation, the iterations (logged to
// out_dir/metrics.jsonl and TensorBoard against environment steps), greedy evaluations every
// eval_every iterations and at the end, out_dir/summary.textproto (PpoSummary) and
// out_dir/ppo.safetensors. Throws std::invalid_argument naming the field for a bad spec.
struct PpoRunOptions {
  std::string out_dir;
  int threads = 0;  // 0: the spec's
  std::function<void(const std::string&)> progress;
};
proto::PpoSummary run_ppo_job(const proto::JobSpec& spec, const PpoRunOptions& o);

// The spec's PPO settings with the defaults filled in, and the policy's TrainingSetup.
PpoConfig ppo_config(const proto::JobSpec& spec);
proto::JobSpec ppo_training_spec(const proto::JobSpec& spec);

}  // namespace laof::jobs
