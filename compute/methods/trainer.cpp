#include "methods/trainer.h"

#include <algorithm>
#include <stdexcept>

#include "nn/optim/clip.h"
#include "nn/optim/ranges.h"

namespace laof::methods {

namespace {
// The loss terms of a reduced metrics vector (kNumMetrics leading entries).
void set_loss_terms(const std::vector<double>& x, StepMetrics& m) {
  m.loss = static_cast<float>(x[kLoss]);
  m.fdm = static_cast<float>(x[kFdm]);
  m.vq = static_cast<float>(x[kVq]);
  m.flow = static_cast<float>(x[kFlow]);
  m.action = static_cast<float>(x[kAction]);
  m.kl = static_cast<float>(x[kKl]);
}
}  // namespace

std::vector<std::pair<std::string, double>> log_scalars(const StepMetrics& m) {
  return {{"loss", m.loss},          {"wm_loss", m.fdm},         {"vq_loss", m.vq},
          {"fm_loss", m.flow},       {"action_loss", m.action},  {"kl", m.kl},
          {"vq_perp", m.perplexity}, {"grad_norm", m.grad_norm}, {"lr", m.lr}};
}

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
  if (cfg_.reduce_ranges > 1) {
    if (local_sgd())
      throw std::invalid_argument("TrainConfig: reduce_ranges > 1 needs sync_every 0 or 1");
    nn::flat_ranges(model.store().params.total(), cfg_.reduce_ranges);  // throws if too many
  }
}

void Trainer::shard_gradient(int64_t step, int shard, nn::ShardBuffers& out) const {
  gradient_at(step, shard, params_.data(), buffers_.data(),
              1.f / static_cast<float>(cfg_.micro_shards), out);
}

void Trainer::gradient_at(int64_t step, int shard, const float* params, const float* buffers,
                          float share, nn::ShardBuffers& out) const {
  const int shard_size = cfg_.batch_size / cfg_.micro_shards;
  if (out.grads.size() != static_cast<size_t>(model_.store().params.total()) ||
      out.stats.size() != static_cast<size_t>(model_.store().stats.total()) ||
      out.metrics.size() < kNumMetrics)
    throw std::invalid_argument("shard_gradient: output buffers do not match the model");
  const Batch b = source_(step, shard, shard_size);
  if (b.size() != shard_size)
    throw std::runtime_error("batch source returned " + std::to_string(b.size()) +
                             " samples for shard " + std::to_string(shard) + ", expected " +
                             std::to_string(shard_size));
  nn::Graph g(model_.store(), params, out.grads.data(), buffers, out.stats.data(),
              nn::Mode::kTrain);
  // Reparameterisation noise of a gaussian latent: its own stream per (step, shard).
  nn::CounterRng noise(cfg_.seed,
                       {static_cast<uint64_t>(step), static_cast<uint64_t>(shard), 0x6e6fULL});
  LossTerms t = model_.loss(g, b, &noise);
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
  m.grad_norm = nn::clip_grad_norm(t.grads.data(), static_cast<int64_t>(t.grads.size()),
                                   cfg_.clip_norm, cfg_.reduce_ranges);
  adam_.step(params_.data(), t.grads.data(), m.lr);
  model_.store().apply_stats(t.stats.data(), cfg_.micro_shards, buffers_.data());
  m.perplexity = model_.perplexity(t.stats.data());
  set_loss_terms(t.metrics, m);
  ++step_;
  return m;
}

StepMetrics Trainer::apply_elsewhere(nn::ShardBuffers& t, float grad_norm) {
  StepMetrics m;
  m.step = step_;
  m.lr = cfg_.schedule.lr(step_);
  m.grad_norm = grad_norm;
  model_.store().apply_stats(t.stats.data(), cfg_.micro_shards, buffers_.data());
  m.perplexity = model_.perplexity(t.stats.data());
  set_loss_terms(t.metrics, m);
  ++step_;
  adam_.set_steps(step_);
  return m;
}

StepMetrics Trainer::step() {
  if (local_sgd()) {
    const int64_t round = round_of(step_);
    const std::vector<float> x = state();
    nn::ShardBuffers& total = nn::run_shards(
        model_.store(), cfg_.micro_shards, cfg_.threads, kNumRoundMetrics,
        [&](int shard, nn::ShardBuffers& out) { replica_round(round, shard, x.data(), out); },
        scratch_);
    return apply_round(round, total);
  }
  const int64_t s = step_;
  nn::ShardBuffers& total = nn::run_shards(
      model_.store(), cfg_.micro_shards, cfg_.threads, kNumMetrics,
      [&](int shard, nn::ShardBuffers& out) { shard_gradient(s, shard, out); }, scratch_);
  return apply(total);
}

int64_t Trainer::state_floats() const {
  return 3 * model_.store().params.total() + model_.store().buffers.total();
}

std::vector<float> Trainer::state() const {
  std::vector<float> x;
  x.reserve(static_cast<size_t>(state_floats()));
  x.insert(x.end(), params_.begin(), params_.end());
  x.insert(x.end(), buffers_.begin(), buffers_.end());
  x.insert(x.end(), adam_.m().begin(), adam_.m().end());
  x.insert(x.end(), adam_.v().begin(), adam_.v().end());
  return x;
}

int64_t Trainer::round_length(int64_t round) const {
  const int64_t first = round * cfg_.sync_every;
  return std::max<int64_t>(0,
                           std::min<int64_t>(cfg_.sync_every, cfg_.schedule.total_steps - first));
}

void Trainer::replica_round(int64_t round, int shard, const float* x, nn::ShardBuffers& out) const {
  if (!local_sgd()) throw std::logic_error("replica_round without sync_every > 1");
  if (shard < 0 || shard >= cfg_.micro_shards)
    throw std::invalid_argument("replica_round: shard " + std::to_string(shard) + " outside [0, " +
                                std::to_string(cfg_.micro_shards) + ")");
  const int64_t len = round_length(round), first = round * cfg_.sync_every;
  if (len <= 0)
    throw std::invalid_argument("replica_round: round " + std::to_string(round) +
                                " is past the last step");
  const nn::ParamStore& store = model_.store();
  const auto np = static_cast<size_t>(store.params.total());
  const auto nb = static_cast<size_t>(store.buffers.total());
  out.grads.assign(x, x + state_floats());  // the replica's state, updated in place
  float* p = out.grads.data();
  float* b = p + np;
  nn::AdamW opt(static_cast<int64_t>(np), cfg_.adamw);
  std::copy(b + nb, b + nb + np, opt.m().begin());
  std::copy(b + nb + np, b + nb + 2 * np, opt.v().begin());
  opt.set_steps(first);
  std::vector<double> metrics(kNumRoundMetrics, 0.0);
  nn::ShardBuffers g = nn::ShardBuffers::zeros(store, kNumMetrics);
  for (int64_t k = 0; k < len; ++k) {
    const int64_t step = first + k;
    g.reset(store, kNumMetrics);
    gradient_at(step, shard, p, b, 1.f, g);
    const float norm = nn::clip_grad_norm(g.grads.data(), static_cast<int64_t>(np), cfg_.clip_norm);
    opt.step(p, g.grads.data(), cfg_.schedule.lr(step));
    store.apply_stats(g.stats.data(), 1, b);
    for (size_t i = 0; i < kNumMetrics; ++i) metrics[i] += g.metrics[i];
    metrics[kPerplexity] += model_.perplexity(g.stats.data());
    metrics[kGradNorm] += norm;
  }
  std::copy(opt.m().begin(), opt.m().end(), b + nb);
  std::copy(opt.v().begin(), opt.v().end(), b + nb + np);
  const double w = 1.0 / (static_cast<double>(cfg_.micro_shards) * static_cast<double>(len));
  out.metrics.assign(kNumRoundMetrics, 0.0);
  for (size_t i = 0; i < kNumRoundMetrics; ++i) out.metrics[i] = w * metrics[i];
}

StepMetrics Trainer::apply_round(int64_t round, nn::ShardBuffers& t) {
  const int64_t len = round_length(round), first = round * cfg_.sync_every;
  if (first != step_ || len <= 0)
    throw std::invalid_argument("apply_round: round " + std::to_string(round) +
                                " does not start at step " + std::to_string(step_));
  if (static_cast<int64_t>(t.grads.size()) != state_floats() || t.metrics.size() < kNumRoundMetrics)
    throw std::invalid_argument("apply_round: the summed state does not match the model");
  const float inv = 1.f / static_cast<float>(cfg_.micro_shards);
  const size_t np = params_.size(), nb = buffers_.size();
  const float* x = t.grads.data();
  for (size_t i = 0; i < np; ++i) params_[i] = x[i] * inv;
  for (size_t i = 0; i < nb; ++i) buffers_[i] = x[np + i] * inv;
  for (size_t i = 0; i < np; ++i) adam_.m()[i] = x[np + nb + i] * inv;
  for (size_t i = 0; i < np; ++i) adam_.v()[i] = x[2 * np + nb + i] * inv;
  adam_.set_steps(first + len);
  StepMetrics m;
  m.step = step_ + len - 1;
  m.lr = cfg_.schedule.lr(m.step);
  set_loss_terms(t.metrics, m);
  m.perplexity = static_cast<float>(t.metrics[kPerplexity]);
  m.grad_norm = static_cast<float>(t.metrics[kGradNorm]);
  step_ += len;
  return m;
}

}  // namespace laof::methods
