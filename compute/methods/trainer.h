#pragma once
// Stage-1 trainer: one optimizer step = micro-shard gradients reduced in shard order, then
// global-norm clipping, AdamW with the paper's schedule, and the BN / VQ-EMA statistics update.
//
// The split is the service's contract (DEVELOPERS.md): shard_gradient(step, shard) is what a
// worker computes (data chosen by the counter RNG from (seed, step, shard), single-threaded),
// apply(total) is what the coordinator does with the shard-ordered sum.
#include <cstdint>
#include <functional>

#include "methods/latent_action_model.h"
#include "nn/optim/adamw.h"
#include "nn/optim/schedule.h"
#include "nn/shards.h"

namespace laof::methods {

struct TrainConfig {
  int batch_size = 32;
  int micro_shards = 4;  // part of the job: results do not depend on threads or workers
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

struct StepMetrics {
  int64_t step = 0;
  float lr = 0.f, loss = 0.f, fdm = 0.f, vq = 0.f, flow = 0.f, action = 0.f, kl = 0.f;
  float perplexity = 0.f, grad_norm = 0.f;
};

class Trainer {
 public:
  Trainer(const LatentActionModel& model, TrainConfig cfg, BatchSource source);
  // The gradient, statistics and metrics of one micro-shard, added into `out` (zeroed by the
  // caller). Single-threaded and deterministic.
  void shard_gradient(int64_t step, int shard, nn::ShardBuffers& out) const;
  // One optimizer step from the shard-ordered sum. Clips total.grads in place.
  StepMetrics apply(nn::ShardBuffers& total);
  StepMetrics step();  // shard_gradient for all shards on cfg.threads threads, then apply

  const std::vector<float>& params() const { return params_; }
  const std::vector<float>& buffers() const { return buffers_; }
  std::vector<float>& params() { return params_; }
  std::vector<float>& buffers() { return buffers_; }
  nn::AdamW& optimizer() { return adam_; }
  int64_t steps_done() const { return step_; }
  void set_steps_done(int64_t s) { step_ = s; }

 private:
  const LatentActionModel& model_;
  TrainConfig cfg_;
  BatchSource source_;
  std::vector<float> params_, buffers_;
  nn::AdamW adam_;
  int64_t step_ = 0;
  std::vector<nn::ShardBuffers> scratch_;  // per-shard buffers reused across steps
};

}  // namespace laof::methods
