#include "jobs/latent_policy.h"

#include <algorithm>
#include <stdexcept>

#include "methods/text_embedding.h"
#include "nn/ops/elementwise.h"
#include "nn/ops/loss.h"
#include "nn/optim/clip.h"

namespace laof::jobs {

int action_outputs(const methods::ModelConfig& cfg) {
  return cfg.action_dim > 0 ? cfg.action_dim : cfg.num_actions;
}

LatentPolicy::LatentPolicy(const methods::ModelConfig& cfg, int v, int outputs)
    : encoder(store, "policy", 3, cfg.impala_channels, cfg.image_size, cfg.image_size,
              cfg.impala_features),
      head(store, "policy.head", cfg.impala_features, outputs > 0 ? outputs : cfg.latent_dim()),
      num_instructions(v) {
  // With language the frozen text embedding [V, text_dim] replaces the one-hot ids.
  if (v > 0 && cfg.text_dim > 0) {
    if (static_cast<int>(cfg.instructions.size()) != v)
      throw std::logic_error("LatentPolicy: " + std::to_string(v) + " instruction ids but a " +
                             std::to_string(cfg.instructions.size()) +
                             "-word vocabulary (build it from BatchData::resolved's setup)");
    text = methods::text_table(cfg.instructions, cfg.text_dim);
  }
  if (v > 0)
    instruction = nn::Linear(store, "policy.instruction", cfg.text_dim > 0 ? cfg.text_dim : v,
                             outputs > 0 ? outputs : cfg.latent_dim(), false);
}

nn::Var LatentPolicy::operator()(nn::Graph& g, nn::Var obs, const std::vector<int>& instr) const {
  nn::Var z = head(g, encoder(g, obs));
  if (num_instructions == 0) return z;
  const int b = g.value(obs).dim(0);
  if (static_cast<int>(instr.size()) != b)
    throw std::invalid_argument("LatentPolicy: " + std::to_string(instr.size()) +
                                " instruction ids for a batch of " + std::to_string(b));
  for (int k : instr)
    if (k >= num_instructions)
      throw std::invalid_argument("LatentPolicy: instruction id out of range");
  if (text.defined())
    return nn::add(g, z, instruction(g, g.constant(methods::text_rows(text, instr))));
  nn::Tensor onehot = nn::Tensor::zeros({b, num_instructions});
  for (int i = 0; i < b; ++i) {
    const int k = instr[static_cast<size_t>(i)];
    if (k >= 0) onehot[static_cast<int64_t>(i) * num_instructions + k] = 1.f;
  }
  return nn::add(g, z, instruction(g, g.constant(onehot)));
}

nn::Tensor idm_latents(const methods::LatentActionModel& model, const std::vector<float>& params,
                       const std::vector<float>& buffers, const methods::Batch& b) {
  nn::Graph g(model.store(), params.data(), nullptr, buffers.data(), nullptr, nn::Mode::kEval);
  return g.value(model.idm_latent(g, b));
}

ColumnMoments column_moments(const float* x, int n, int d) {
  ColumnMoments m;
  m.mean.assign(static_cast<size_t>(d), 0.0);
  m.var.assign(static_cast<size_t>(d), 0.0);
  if (n <= 0) return m;
  for (int j = 0; j < d; ++j) {
    double mu = 0.0, v = 0.0;
    for (int i = 0; i < n; ++i) mu += x[static_cast<size_t>(i) * d + j];
    mu /= n;
    for (int i = 0; i < n; ++i) {
      const double e = x[static_cast<size_t>(i) * d + j] - mu;
      v += e * e;
    }
    m.mean[static_cast<size_t>(j)] = mu;
    m.var[static_cast<size_t>(j)] = v / n;
  }
  return m;
}

IdmActivations idm_activations(const methods::LatentActionModel& model,
                               const std::vector<float>& params, const std::vector<float>& buffers,
                               const methods::Batch& b) {
  nn::Graph g(model.store(), params.data(), nullptr, buffers.data(), nullptr, nn::Mode::kEval);
  const methods::LatentActionModel::IdmPass p = model.idm_pass(g, b);
  return {g.value(p.latent), g.value(p.features), g.value(p.trunk)};
}

Distiller::Distiller(const methods::LatentActionModel& model, const std::vector<float>& idm_params,
                     const std::vector<float>& idm_buffers, BatchData& data, const TrainingSetup& s,
                     int threads)
    : model_(model),
      idm_params_(idm_params),
      idm_buffers_(idm_buffers),
      data_(data),
      setup_(s),
      threads_(threads),
      bc_(methods::traits(s.model.method).behaviour_cloning),
      policy_(s.model, static_cast<int>(data.instructions().size()),
              bc_ ? action_outputs(s.model) : 0),
      params_(policy_.store.init_params(nn::hash_u64(s.train.seed, kDistillStream))),
      adam_(policy_.store.params.total(), s.train.adamw) {}

void Distiller::shard_gradient(int64_t step, int shard, nn::ShardBuffers& out) const {
  const int shards = setup_.train.micro_shards;
  if (shard < 0 || shard >= shards)
    throw std::invalid_argument("distillation shard " + std::to_string(shard) + " outside [0, " +
                                std::to_string(shards) + ")");
  if (out.grads.size() != params_.size() || out.metrics.size() != kMetrics)
    throw std::invalid_argument(
        "Distiller::shard_gradient: output buffers do not match the policy");
  const int n = setup_.distill.batch_size / shards;
  const methods::Batch b = data_.draw(bc_ ? Pool::kLabelled : Pool::kAll,
                                      static_cast<uint64_t>(step), kDistillStream + shard, n);
  nn::Graph g(policy_.store, params_.data(), out.grads.data(), nullptr, nullptr, nn::Mode::kTrain);
  const nn::Var pi = policy_(g, g.constant(b.obs_t), b.instruction);
  nn::Var loss;
  if (!bc_)
    loss = nn::mse_loss(g, pi, g.constant(idm_latents(model_, idm_params_, idm_buffers_, b)));
  else if (b.actions_cont.defined())
    loss = nn::mse_loss(g, pi, g.constant(b.actions_cont));
  else
    loss = nn::cross_entropy(g, pi, b.actions);
  const float share = 1.f / static_cast<float>(shards);
  g.backward(loss, share);
  out.metrics[0] = share * g.value(loss)[0];
}

DistillMetrics Distiller::apply(nn::ShardBuffers& total) {
  if (total.grads.size() != params_.size() || total.metrics.size() != kMetrics)
    throw std::invalid_argument("Distiller::apply: " + std::to_string(total.grads.size()) +
                                " gradients for " + std::to_string(params_.size()) + " parameters");
  DistillMetrics m;
  m.step = step_;
  m.lr = setup_.distill.schedule.lr(step_);
  m.grad_norm = nn::clip_grad_norm(total.grads.data(), static_cast<int64_t>(total.grads.size()),
                                   setup_.train.clip_norm);
  adam_.step(params_.data(), total.grads.data(), m.lr);
  m.loss = static_cast<float>(total.metrics[0]);
  ++step_;
  return m;
}

DistillMetrics Distiller::step() {
  const int64_t s = step_;
  nn::ShardBuffers& total = nn::run_shards(
      policy_.store, setup_.train.micro_shards, threads_, kMetrics,
      [&](int shard, nn::ShardBuffers& out) { shard_gradient(s, shard, out); }, scratch_);
  return apply(total);
}

double latent_variance(const std::vector<nn::Tensor>& z) {
  if (z.empty() || z.front().dim(0) == 0)
    throw std::invalid_argument("latent_variance: no latents");
  const int d = z.front().dim(1);
  std::vector<double> mean(static_cast<size_t>(d), 0.0);
  int64_t n = 0;
  for (const nn::Tensor& t : z) {
    if (t.dim(1) != d) throw std::invalid_argument("latent_variance: latents of unequal width");
    for (int i = 0; i < t.dim(0); ++i)
      for (int j = 0; j < d; ++j)
        mean[static_cast<size_t>(j)] += t[static_cast<int64_t>(i) * d + j];
    n += t.dim(0);
  }
  for (double& m : mean) m /= static_cast<double>(n);
  double sq = 0.0;
  for (const nn::Tensor& t : z)
    for (int i = 0; i < t.dim(0); ++i)
      for (int j = 0; j < d; ++j) {
        const double e = t[static_cast<int64_t>(i) * d + j] - mean[static_cast<size_t>(j)];
        sq += e * e;
      }
  return sq / (static_cast<double>(n) * d);
}

void Distiller::prepare_test(Pool pool, uint64_t stream, int n) {
  if (bc_) throw std::logic_error("Distiller::prepare_test: bc has no latent target");
  if (n <= 0) throw std::invalid_argument("Distiller::prepare_test: no test windows asked for");
  test_batches_.clear();
  test_latents_.clear();
  const std::vector<data::Window> all = data_.choose(pool, 0, stream, n);
  for (int start = 0; start < n; start += 64) {
    const std::vector<data::Window> w(all.begin() + start, all.begin() + std::min(n, start + 64));
    test_batches_.push_back(data_.read(pool, w));
    test_latents_.push_back(idm_latents(model_, idm_params_, idm_buffers_, test_batches_.back()));
  }
  test_variance_ = latent_variance(test_latents_);
}

bool Distiller::curve_point(int64_t done, int64_t steps) {
  const int64_t every = std::max<int64_t>(1, steps / 20);
  return done % every == 0 || done == steps;
}

std::vector<std::pair<std::string, double>> Distiller::curve_scalars() const {
  const DistillTestScore t = test_score();
  return {{"distill/test_mse", t.mse}, {"distill/test_mse_ratio", t.ratio}};
}

DistillTestScore Distiller::test_score() const {
  if (test_batches_.empty()) throw std::logic_error("Distiller::test_score before prepare_test");
  double sum = 0.0;
  DistillTestScore r;
  for (size_t c = 0; c < test_batches_.size(); ++c) {
    const methods::Batch& b = test_batches_[c];
    const nn::Tensor& z = test_latents_[c];
    nn::Graph g(policy_.store, params_.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
    const nn::Tensor p = g.value(policy_(g, g.constant(b.obs_t), b.instruction));
    for (int64_t i = 0; i < p.size(); ++i) sum += (p[i] - z[i]) * (p[i] - z[i]);
    r.windows += b.size();
  }
  r.mse = sum / (static_cast<double>(r.windows) * setup_.model.latent_dim());
  r.variance = test_variance_;
  if (r.variance > 0.0) r.ratio = r.mse / r.variance;
  return r;
}

ActionScore score_actions(BatchData& data, Pool pool, int64_t max, uint64_t stream,
                          const std::function<nn::Tensor(const methods::Batch&)>& scores) {
  const std::vector<data::Window> all = data.distinct_windows(pool, max, stream);
  double sum = 0.0;
  int64_t elements = 0;
  std::vector<int64_t> counts;
  const int64_t n = static_cast<int64_t>(all.size());
  for (int64_t start = 0; start < n; start += 64) {
    const std::vector<data::Window> w(all.begin() + start, all.begin() + std::min(n, start + 64));
    const methods::Batch b = data.read(pool, w);
    const nn::Tensor p = scores(b);
    if (b.actions_cont.defined()) {
      for (int64_t i = 0; i < p.size(); ++i)
        sum += (p[i] - b.actions_cont[i]) * (p[i] - b.actions_cont[i]);
      elements += p.size();
    } else {
      const std::vector<int> pick = nn::argmax_rows(p);
      for (size_t i = 0; i < pick.size(); ++i) {
        sum += pick[i] == b.actions[i] ? 1.0 : 0.0;
        if (b.actions[i] >= static_cast<int>(counts.size()))
          counts.resize(static_cast<size_t>(b.actions[i]) + 1, 0);
        ++counts[static_cast<size_t>(b.actions[i])];
      }
      elements += static_cast<int64_t>(pick.size());
    }
  }
  ActionScore r;
  r.windows = n;
  r.score = elements > 0 ? sum / static_cast<double>(elements) : 0.0;
  for (int64_t c : counts) r.chance = std::max(r.chance, static_cast<double>(c) / n);
  return r;
}

Distiller::ActionScore Distiller::action_score(Pool pool, int64_t max, uint64_t stream) {
  if (!bc_) throw std::logic_error("Distiller::action_score: only for bc");
  return score_actions(data_, pool, max, stream, [&](const methods::Batch& b) {
    nn::Graph g(policy_.store, params_.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
    return g.value(policy_(g, g.constant(b.obs_t), b.instruction));
  });
}

}  // namespace laof::jobs
