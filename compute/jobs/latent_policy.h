#pragma once
// Stage 2: latent labelling by the frozen IDM and distillation of the latent policy.
//
//   pi(o_t) = Linear_F->D(ImpalaEncoder_3->F(o_t))                       [B,3,S,S] -> [B,D]
//             + E onehot(instruction)   for tasks with instructions (`reach`): E [V, D] a
//             learned embedding of the V training instructions (an unknown one adds 0);
//             with language (model.language bag_of_words): + W e(instruction), e the frozen
//             text embedding [text_dim] (methods/text_embedding.h), W [D, text_dim] learned
//   z_t     = the frozen stage-1 IDM's continuous latent of (o_t, o_t+1) (eval mode; the
//             pre-quantisation z for vq, mu for gaussian: what the probe sees)
//   loss    = mse(pi(o_t), z_t)
// (reference-facts.md: IMPALA CNN on o_t -> Linear(256) -> Linear(128), MSE to the IDM's
// continuous latent; lr 2e-4, warm-up then linear to 0.) The IMPALA widths are the IDM's.
// A step is micro-shard gradients (windows of (step, shard) from the training pool, stream
// offset kDistillStream so they differ from stage 1's) reduced in shard order, clipped at the
// stage-1 clip norm, then AdamW: the same determinism contract as stage 1. step() is
// shard_gradient() for every shard + the shard-ordered sum + apply(); the service runs the
// same three pieces on workers and the coordinator (bitwise the same parameters).
//
// Behaviour cloning (method `bc`, the upper bound of stage 3; no stage 1, no IDM):
//   pi(o_t) = the same network with n outputs (n actions, or the action size when continuous)
//   loss    = cross_entropy(pi(o_t), a_t)  (discrete)  or  mse(pi(o_t), a_t)  (continuous)
//             on windows of the labelled subset (dataset_batches.h: every training window at
//             action_ratio 1), drawn, sharded, reduced and applied exactly as above.
// Its rollouts act with the policy's own outputs (rollout.h rollout_policy).
//
// Scoring stage 2 (not bc): the test MSE alone means nothing, so it is reported next to the
// variance of the frozen IDM's latent over the same windows (the MSE of always predicting
// their mean latent) and the ratio mse / variance (1: no better than the mean, 0: perfect).
// The windows are fixed once (prepare_test) and their latents computed once: the IDM is
// frozen, so every point of the stage-2 curve scores the same targets.
#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

#include "jobs/dataset_batches.h"
#include "methods/latent_action_model.h"
#include "nn/blocks/impala.h"
#include "nn/modules.h"
#include "nn/optim/adamw.h"
#include "nn/shards.h"

namespace laof::jobs {

inline constexpr uint64_t kDistillStream = 1u << 20;

struct LatentPolicy {
  nn::ParamStore store;
  nn::ImpalaEncoder encoder;
  nn::Linear head;
  nn::Linear instruction;  // V > 0 only: one-hot [B,V] (or e [B,text_dim]) -> [B,D], no bias
  int num_instructions = 0;
  nn::Tensor text;  // [V, text_dim] with language, else undefined
  // D = `outputs` (0: cfg.latent_dim()).
  LatentPolicy(const methods::ModelConfig& cfg, int num_instructions, int outputs = 0);
  // instr: [B] ids in [0, V) or -1 (ignored when V = 0; required then otherwise).
  nn::Var operator()(nn::Graph& g, nn::Var obs, const std::vector<int>& instr) const;  // [B,D]
};

// The width of an action head: the action size when continuous, else the action count.
int action_outputs(const methods::ModelConfig& cfg);

// The frozen IDM's continuous latents of a batch: [B, D] (eval mode, single-threaded).
nn::Tensor idm_latents(const methods::LatentActionModel& model, const std::vector<float>& params,
                       const std::vector<float>& buffers, const methods::Batch& b);
// The frozen IDM's latent (as idm_latents), features (the latent head's input,
// [B, impala_features]) and trunk (the features' input, [B, c*h*w]), the last two after their
// ReLUs, from one forward pass (eval mode, single-threaded).
struct IdmActivations {
  nn::Tensor latent, features, trunk;
};
IdmActivations idm_activations(const methods::LatentActionModel& model,
                               const std::vector<float>& params, const std::vector<float>& buffers,
                               const methods::Batch& b);

// Per column of x [n, d] (row-major): the mean and the population variance (sum / n).
struct ColumnMoments {
  std::vector<double> mean, var;
};
ColumnMoments column_moments(const float* x, int n, int d);

// The mean over rows and dimensions of (z - the mean row of z)^2 for z [N, D]: the MSE of always
// predicting the mean latent. Throws on an empty z.
double latent_variance(const std::vector<nn::Tensor>& z);

// A state -> action policy scored offline against the true actions of distinct windows of
// `pool` (at most `max`, all when 0; BatchData::distinct_windows): the accuracy of the
// argmax of scores(batch) [B, n] against a_t (discrete) or its MSE to a_t (continuous).
struct ActionScore {
  double score = 0.0;
  int64_t windows = 0;
  double chance = 0.0;  // discrete: the share of the most frequent action in the windows
};
ActionScore score_actions(BatchData& data, Pool pool, int64_t max, uint64_t stream,
                          const std::function<nn::Tensor(const methods::Batch&)>& scores);

struct DistillTestScore {
  double mse = 0.0;       // pi(o_t) against the IDM latent, per element
  double variance = 0.0;  // latent_variance of those latents
  double ratio = std::numeric_limits<double>::quiet_NaN();  // mse / variance (NaN if 0)
  int64_t windows = 0;
};

struct DistillMetrics {
  int64_t step = 0;
  float lr = 0.f, loss = 0.f, grad_norm = 0.f;
};

class Distiller {
 public:
  Distiller(const methods::LatentActionModel& model, const std::vector<float>& idm_params,
            const std::vector<float>& idm_buffers, BatchData& data, const TrainingSetup& s,
            int threads);
  DistillMetrics step();
  // The gradient (and metric 0: the loss share) of micro-shard `shard` of step `step` at the
  // current parameters, added into `out` (zeroed by the caller to the policy's layout with
  // kMetrics metrics, as Trainer::shard_gradient).
  static constexpr size_t kMetrics = 1;
  void shard_gradient(int64_t step, int shard, nn::ShardBuffers& out) const;
  // Clip + AdamW with the shard-ordered sum of one step's shard results.
  DistillMetrics apply(nn::ShardBuffers& sum);
  const LatentPolicy& policy() const { return policy_; }
  const std::vector<float>& params() const { return params_; }
  std::vector<float>& params() { return params_; }
  nn::AdamW& optimizer() { return adam_; }
  int64_t steps_done() const { return step_; }
  void set_steps_done(int64_t s) { step_ = s; }
  // Fixes the test set: n windows of `pool` (windows of step 0, stream `stream`) and their IDM
  // latents. Not for bc (it has no latent target).
  void prepare_test(Pool pool, uint64_t stream, int n);
  // The test set of the stage-2 curve (`laof train` and the service's evaluation jobs alike):
  // kTestCurveWindows windows of the test pool drawn with kTestCurveStream.
  static constexpr uint64_t kTestCurveStream = 0x6576616cULL;
  static constexpr int kTestCurveWindows = 256;
  // The current policy on the prepared test set (eval mode); throws before prepare_test.
  DistillTestScore test_score() const;
  // Whether the curve has a point after `done` of `steps` steps: before the first, every
  // max(1, steps / 20) steps and after the last.
  static bool curve_point(int64_t done, int64_t steps);
  // The curve's scalars of the current policy: distill/test_mse, distill/test_mse_ratio.
  std::vector<std::pair<std::string, double>> curve_scalars() const;
  // The prepared test latents, one [<=64, D] tensor per chunk of windows.
  const std::vector<nn::Tensor>& test_latents() const { return test_latents_; }
  // bc: score_actions with scores pi(o_t).
  using ActionScore = jobs::ActionScore;
  ActionScore action_score(Pool pool, int64_t max, uint64_t stream);
  bool behaviour_cloning() const { return bc_; }

 private:
  const methods::LatentActionModel& model_;
  const std::vector<float>& idm_params_;
  const std::vector<float>& idm_buffers_;
  BatchData& data_;
  TrainingSetup setup_;
  int threads_;
  bool bc_ = false;
  LatentPolicy policy_;
  std::vector<float> params_;
  nn::AdamW adam_;
  int64_t step_ = 0;
  std::vector<nn::ShardBuffers> scratch_;
  std::vector<methods::Batch> test_batches_;
  std::vector<nn::Tensor> test_latents_;
  double test_variance_ = 0.0;
};

}  // namespace laof::jobs
