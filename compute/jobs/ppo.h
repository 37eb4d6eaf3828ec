#pragma once
// PPO in the dataset's environment (issue 15 item 5): LAPO's PROCGEN stage 3, fine-tuning the
// stage-2 latent policy with a new action head, and PPO from scratch as its baseline.
//
//   network    the latent policy's IMPALA encoder ("policy") and head ("policy.head":
//              features -> latent D), named as in jobs/latent_policy.h so that a stage-2
//              policy loads by slot name; an action head "ppo.actor" Linear(D -> A) on the
//              latent (initial weights scaled by 0.01: the first policy is near uniform) and a
//              value head "ppo.critic" Linear(features -> 1); for method bc the policy's head
//              (features -> A) gives the logits and there is no ppo.actor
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

// Behaviour cloning's policy (method bc: its head is already the action space) is fine-tuned
// with its head as the logits and no ppo.actor.
struct PpoNet {
  bool direct = false;  // method bc: logits = head(features)
  nn::ParamStore store;
  nn::ImpalaEncoder encoder;
  nn::Linear head, actor, critic;
  PpoNet(const methods::ModelConfig& cfg, int num_actions);
  struct Out {
    nn::Var logits, value;  // [B,A], [B,1]
  };
  Out operator()(nn::Graph& g, nn::Var obs) const;
};

// Where one environment copy stands, enough to rebuild it anywhere: a fresh copy reset with
// ppo_episode_seed(seed, copy, episode) and stepped with `actions` is in the copy's state (the
// task environments are deterministic given the seed and the actions; a replay that ends the
// episode early is an error).
struct PpoCopy {
  uint64_t episode = 0;      // index of the current episode of this copy (0: the first)
  std::vector<int> actions;  // taken in the current episode so far
};
uint64_t ppo_episode_seed(uint64_t seed, int copy, uint64_t episode);

// One rollout group's samples: copies [first, first + count) stepped `horizon` times; index
// k * horizon + t for copy first + k. As a flat float tensor (the wire):
// obs | logp | value | reward | action | done | bootstrap | ended.
struct PpoGroupSamples {
  int first = 0, count = 0, horizon = 0;
  std::vector<float> obs;  // [count*horizon, 3,S,S]
  std::vector<float> logp, value, reward;
  std::vector<int> action;
  std::vector<char> done;
  std::vector<float> bootstrap;  // [count]: V(o) after the last step
  std::vector<float> ended;      // returns of the episodes that ended, in (t, copy) order
  std::vector<float> flat() const;
  static int64_t flat_size(int count, int horizon, int obs_numel, int64_t ended) {
    return static_cast<int64_t>(count) * horizon * (obs_numel + 5) + count + ended;
  }
  // Throws std::runtime_error when `data` is not the size of (count, horizon, obs_numel,
  // n_ended) or holds an action outside [0, actions) or a done flag other than 0 / 1.
  static PpoGroupSamples from_flat(const std::vector<float>& data, int first, int count,
                                   int horizon, int obs_numel, int actions, int64_t n_ended);
};

// One micro-shard of a minibatch: `n` samples and their targets (advantages already
// normalised over the minibatch). Flat: obs | action | old_logp | advantage | return.
struct PpoSlice {
  int n = 0;
  std::vector<float> obs;  // [n, 3,S,S]
  std::vector<int> action;
  std::vector<float> old_logp, advantage, ret;
  void append_flat(std::vector<float>& out) const;
  static int64_t flat_size(int n, int obs_numel) {
    return static_cast<int64_t>(n) * (obs_numel + 4);
  }
  // Throws std::runtime_error for a wrong size or an action outside [0, actions).
  static PpoSlice from_flat(const float* data, int n, int obs_numel, int actions);
};

// The stateless compute of PPO, the same in the learner's process and on a service worker:
// a rollout group with given parameters and copies, a micro-shard's gradient, the greedy
// scores.
class PpoModel {
 public:
  PpoModel(const methods::ModelConfig& cfg, int num_actions, const PpoConfig& c,
           PpoEnvFactory make);
  // Steps the group's copies (rebuilt from `copies`, one per copy of the group) `horizon`
  // times with actions drawn by CounterRng(seed', {iteration, copy, t}).
  PpoGroupSamples rollout(const float* params, int64_t iteration, int group,
                          const std::vector<PpoCopy>& copies) const;
  // The gradient of `share` times the slice's mean PPO loss into out.grads; out.metrics =
  // share * {loss, policy, value, entropy, approx_kl, clip_fraction}.
  static constexpr size_t kMetrics = 6;
  void shard_gradient(const float* params, const PpoSlice& slice, float share,
                      nn::ShardBuffers& out) const;
  nn::Tensor logits(const float* params, const nn::Tensor& obs) const;  // eval mode
  int groups() const { return (cfg_.envs + kRolloutGroup - 1) / kRolloutGroup; }
  int group_size(int group) const;
  int obs_numel() const { return obs_numel_; }
  int num_actions() const { return num_actions_; }
  const PpoNet& net() const { return net_; }
  const PpoConfig& config() const { return cfg_; }

 private:
  PpoNet net_;
  PpoConfig cfg_;
  PpoEnvFactory make_;
  int num_actions_, size_, obs_numel_;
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

// The learner: parameters, AdamW, the copies' states and the iteration's samples. iterate()
// runs a whole iteration in this process; the service runs the same iteration in parts:
//   copies(g) -> PpoModel::rollout on a worker -> accept(g, samples), for every group;
//   begin_update(); for k < updates(): slices(k) -> shard_gradient per slice on workers ->
//   the shard-ordered sum -> apply(sum); end_iteration().
// Both give bitwise the same parameters (the sum as nn::run_shards computes it).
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

  std::vector<PpoCopy> copies(int group) const;
  void accept(int group, PpoGroupSamples s);  // throws std::runtime_error for another group's shape
  void begin_update();                        // every group accepted: GAE
  int updates() const { return cfg_.epochs * cfg_.minibatches; }
  int updates_done() const { return update_; }
  std::vector<PpoSlice> slices() const;  // the next update's micro-shard slices
  void apply(nn::ShardBuffers& total);   // clip, AdamW; the next update
  PpoIteration end_iteration();          // every update applied

  // Between iterations: the state that resumes the run bitwise (parameters, AdamW, the copies,
  // the iterations done). restore() throws std::invalid_argument for another network's sizes
  // or copy count, std::logic_error inside an iteration.
  const std::vector<PpoCopy>& all_copies() const { return copy_; }
  const nn::AdamW& optimizer() const { return adam_; }
  void restore(std::vector<float> params, nn::AdamW adam, std::vector<PpoCopy> copies,
               int64_t iterations_done);

  // Action logits of observations [B,3,S,S] (eval mode): the greedy policy's scores.
  nn::Tensor logits(const nn::Tensor& obs) const { return model_.logits(params_.data(), obs); }
  const std::vector<float>& params() const { return params_; }
  const PpoNet& net() const { return model_.net(); }
  const PpoModel& model() const { return model_; }
  int64_t iterations_done() const { return iteration_; }
  int64_t samples_per_iteration() const { return static_cast<int64_t>(cfg_.envs) * cfg_.horizon; }

 private:
  PpoModel model_;
  PpoConfig cfg_;
  int threads_;
  std::vector<float> params_;
  nn::AdamW adam_;
  std::vector<nn::ShardBuffers> scratch_;
  std::vector<PpoCopy> copy_;
  int64_t iteration_ = 0;
  // This iteration: samples (index copy * horizon + t), accepted groups, updates applied, the
  // sums of the updates' metrics.
  std::vector<float> obs_, logp_, value_, reward_, adv_, ret_;
  std::vector<int> action_;
  std::vector<char> done_;
  std::vector<float> bootstrap_;
  std::vector<std::vector<float>> group_ended_;
  std::vector<bool> accepted_;
  int update_ = 0;
  std::vector<double> sums_;
  float grad_norm_ = 0.f;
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
