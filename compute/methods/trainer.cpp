#include "methods/trainer.h"

#include <stdexcept>

#include "nn/optim/clip.h"

namespace laof::methods {

Trainer::Trainer(const LatentActionModel& model, TrainConfig cfg, BatchSource source)
    : model_(model),
      cfg_(cfg),
      source_(std::move(source)),
      params_(model.store().init_params(cfg.seed)),
      buffers_(model.store().init_buffers(cfg.seed)),
      adam_(model.store().params.total(), cfg.adamw) {
  if (cfg_.micro_shards <= 0 || cfg_.batch_size % cfg_.micro_shards != 0)
    throw std::invalid_argument("TrainConfig: batch_size " + std::to_string(cfg_.batch_size) +
                                " must be a positive multiple of micro_shards " +
                                std::to_string(cfg_.micro_shards));
}

void Trainer::shard_gradient(int64_t step, int shard, nn::ShardBuffers& out) const {
  const int shard_size = cfg_.batch_size / cfg_.micro_shards;
  if (out.grads.size() != static_cast<size_t>(model_.store().params.total()) ||
      out.stats.size() != static_cast<size_t>(model_.store().stats.total()) ||
      out.metrics.size() != kNumMetrics)
    throw std::invalid_argument("shard_gradient: output buffers do not match the model");
  const Batch b = source_(step, shard, shard_size);
  if (b.size() != shard_size)
    throw std::runtime_error("batch source returned " + std::to_string(b.size()) +
                             " samples for shard " + std::to_string(shard) + ", expected " +
                             std::to_string(shard_size));
  nn::Graph g(model_.store(), params_.data(), out.grads.data(), buffers_.data(), out.stats.data(),
              nn::Mode::kTrain);
  // Reparameterisation noise of a gaussian latent: its own stream per (step, shard).
  nn::CounterRng noise(cfg_.seed,
                       {static_cast<uint64_t>(step), static_cast<uint64_t>(shard), 0x6e6fULL});
  LossTerms t = model_.loss(g, b, &noise);
  const float share = 1.f / static_cast<float>(cfg_.micro_shards);
  g.backward(t.total, share);
  out.metrics[kLoss] = share * g.value(t.total)[0];
  out.metrics[kFdm] = share * t.fdm;
  out.metrics[kVq] = share * t.vq;
  out.metrics[kFlow] = share * t.flow;
  out.metrics[kAction] = share * t.action;
  out.metrics[kKl] = share * t.kl;
}

StepMetrics Trainer::apply(nn::ShardBuffers& t) {
  StepMetrics m;
  m.step = step_;
  m.lr = cfg_.schedule.lr(step_);
  m.grad_norm =
      nn::clip_grad_norm(t.grads.data(), static_cast<int64_t>(t.grads.size()), cfg_.clip_norm);
  adam_.step(params_.data(), t.grads.data(), m.lr);
  model_.store().apply_stats(t.stats.data(), cfg_.micro_shards, buffers_.data());
  m.perplexity = model_.perplexity(t.stats.data());
  m.loss = static_cast<float>(t.metrics[kLoss]);
  m.fdm = static_cast<float>(t.metrics[kFdm]);
  m.vq = static_cast<float>(t.metrics[kVq]);
  m.flow = static_cast<float>(t.metrics[kFlow]);
  m.action = static_cast<float>(t.metrics[kAction]);
  m.kl = static_cast<float>(t.metrics[kKl]);
  ++step_;
  return m;
}

StepMetrics Trainer::step() {
  const int64_t s = step_;
  nn::ShardBuffers& total = nn::run_shards(
      model_.store(), cfg_.micro_shards, cfg_.threads, kNumMetrics,
      [&](int shard, nn::ShardBuffers& out) { shard_gradient(s, shard, out); }, scratch_);
  return apply(total);
}

}  // namespace laof::methods
