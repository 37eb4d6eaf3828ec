#pragma once
// Stage-1 trainer: one optimizer step = micro-shard gradients reduced in shard order, then
// global-norm clipping, AdamW with the paper's schedule, and the BN / VQ-EMA statistics update.
//
// The split is the service's contract (DEVELOPERS.md): shard_gradient(step, shard) is what a
// worker computes (data chosen by the counter RNG from (seed, step, shard), single-threaded),
// apply(total) is what the coordinator does with the shard-ordered sum.
//
// Local SGD (sync_every = K > 1, for slow networks): training runs in rounds of K steps (the
// last one ends at schedule.total_steps). In a round every micro-shard s is a replica that
// starts from the round's state X = params | buffers | AdamW m | AdamW v and takes K steps
// of its own: the gradient of its micro-batch of (step, s) (loss not scaled by the shard
// share: the mean over its batch_size / n samples), clipping, AdamW with lr(step), its own
// BN / VQ-EMA statistics update (apply_stats with 1 shard). The round's result is the mean
// of the replicas' final states, summed in shard order then scaled by 1/n:
//     X' = (((X_0 + X_1) + X_2) + ... + X_{n-1}) * (1/n)        (float, element by element)
// and AdamW's step count advances by the round's length. Each replica depends only on X and
// its own data, so this too is the same for any number of threads or workers; it is not the
// same as exact data parallelism (K = 1), and with one micro-shard it equals exact training.
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "methods/latent_action_model.h"
#include "nn/optim/adamw.h"
#include "nn/optim/schedule.h"
#include "nn/shards.h"

namespace laof::methods {

struct TrainConfig {
  int batch_size = 32;
  int micro_shards = 4;  // part of the job: results do not depend on threads or workers
  int sync_every = 1;    // > 1: local SGD in rounds of that many steps
  // Fixed ranges of the flat gradient (nn/optim/ranges.h), part of the job: the clipping norm
  // is combined from per-range sums in range order (nn/optim/clip.h). 1: one range (the plain
  // sum). Through the service, R > 1 gives each range an owner worker (issue 14).
  int reduce_ranges = 1;
  int threads = 2;
  uint64_t seed = 1;
  nn::LrSchedule schedule;
  float clip_norm = 2.f;
  nn::AdamWConfig adamw;
};

// Returns the micro-batch of `shard` at `step` (shard_size samples). For the *_action methods
// the source decides which steps are labelled (Batch::labelled; the paper: even steps).
using BatchSource = std::function<Batch(int64_t step, int shard, int shard_size)>;

enum Metric : size_t { kLoss = 0, kFdm, kVq, kFlow, kAction, kKl, kNumMetrics };
// Local SGD rounds report these two more (means over replicas and steps).
enum RoundMetric : size_t { kPerplexity = kNumMetrics, kGradNorm, kNumRoundMetrics };

struct StepMetrics {
  int64_t step = 0;
  float lr = 0.f, loss = 0.f, fdm = 0.f, vq = 0.f, flow = 0.f, action = 0.f, kl = 0.f;
  float perplexity = 0.f, grad_norm = 0.f;
};

// The scalars logged for a step (metrics.jsonl, TensorBoard), named like the authors':
// loss, wm_loss, vq_loss, fm_loss, action_loss, kl, vq_perp, grad_norm, lr.
std::vector<std::pair<std::string, double>> log_scalars(const StepMetrics& m);

class Trainer {
 public:
  Trainer(const LatentActionModel& model, TrainConfig cfg, BatchSource source);
  // The gradient, statistics and metrics of one micro-shard, added into `out` (zeroed by the
  // caller). Single-threaded and deterministic.
  void shard_gradient(int64_t step, int shard, nn::ShardBuffers& out) const;
  // One optimizer step from the shard-ordered sum. Clips total.grads in place.
  StepMetrics apply(nn::ShardBuffers& total);
  // The step's bookkeeping when its parameters are updated elsewhere (the owners of the
  // ranges, nn/optim/range_optimizer.h): total holds the stats and metrics (grads unused),
  // grad_norm the norm the owners clipped with. Buffers and the step count advance as in
  // apply(); params() and optimizer() are left as they were (the caller replaces them from
  // the owners' states when it needs them).
  StepMetrics apply_elsewhere(nn::ShardBuffers& total, float grad_norm);
  // Exact (sync_every <= 1): shard_gradient for all shards on cfg.threads threads, then
  // apply. Local SGD: one round (replica_round for all shards, shard-ordered sum,
  // apply_round); steps_done() then advances by the round's length.
  StepMetrics step();

  // Local SGD. The state X holds state_floats() floats (params | buffers | m | v).
  bool local_sgd() const { return cfg_.sync_every > 1; }
  int64_t state_floats() const;
  std::vector<float> state() const;  // X of the current parameters and optimizer
  int64_t round_of(int64_t step) const { return step / cfg_.sync_every; }
  int64_t round_length(int64_t round) const;  // steps in the round (the last may be short)
  // Replica `shard` of round `round` from state X (state_floats() floats): out.grads = its
  // final state, out.metrics = kNumRoundMetrics values already weighted by 1 / (n * length).
  void replica_round(int64_t round, int shard, const float* x, nn::ShardBuffers& out) const;
  // The round from the shard-ordered sum of its replicas (total.grads: summed states).
  StepMetrics apply_round(int64_t round, nn::ShardBuffers& total);

  const std::vector<float>& params() const { return params_; }
  const std::vector<float>& buffers() const { return buffers_; }
  std::vector<float>& params() { return params_; }
  std::vector<float>& buffers() { return buffers_; }
  nn::AdamW& optimizer() { return adam_; }
  const nn::AdamW& optimizer() const { return adam_; }
  const TrainConfig& config() const { return cfg_; }
  int64_t steps_done() const { return step_; }
  void set_steps_done(int64_t s) { step_ = s; }

 private:
  // The gradient of (step, shard) at the given parameters and buffers, loss scaled by share.
  void gradient_at(int64_t step, int shard, const float* params, const float* buffers, float share,
                   nn::ShardBuffers& out) const;

  const LatentActionModel& model_;
  TrainConfig cfg_;
  BatchSource source_;
  std::vector<float> params_, buffers_;
  nn::AdamW adam_;
  int64_t step_ = 0;
  std::vector<nn::ShardBuffers> scratch_;  // per-shard buffers reused across steps
};

}  // namespace laof::methods
