#include "methods/probe.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "nn/blocks/mlp.h"
#include "nn/ops/loss.h"
#include "nn/optim/adamw.h"
#include "nn/rng.h"

namespace laof::methods {
namespace {

struct Split {
  std::vector<int> fit, held;
};

Split split(int n, float held_fraction, uint64_t seed) {
  if (n < 4)
    throw std::invalid_argument("probe: need at least 4 samples, got " + std::to_string(n));
  std::vector<int> perm(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) perm[static_cast<size_t>(i)] = i;
  nn::CounterRng rng(seed, {0x5e11});
  for (size_t i = perm.size(); i > 1; --i) std::swap(perm[i - 1], perm[rng.uniform_index(i)]);
  const int n_held = std::clamp(static_cast<int>(std::lround(n * held_fraction)), 1, n - 1);
  Split s;
  s.held.assign(perm.begin(), perm.begin() + n_held);
  s.fit.assign(perm.begin() + n_held, perm.end());
  return s;
}

// Standardises x[n,d] with the mean/std of the rows in `rows`.
std::vector<float> standardise(const std::vector<float>& x, int n, int d,
                               const std::vector<int>& rows) {
  std::vector<double> mean(static_cast<size_t>(d), 0.0), var(static_cast<size_t>(d), 0.0);
  for (int r : rows)
    for (int j = 0; j < d; ++j) mean[static_cast<size_t>(j)] += x[static_cast<size_t>(r) * d + j];
  for (auto& m : mean) m /= static_cast<double>(rows.size());
  for (int r : rows)
    for (int j = 0; j < d; ++j) {
      const double t = x[static_cast<size_t>(r) * d + j] - mean[static_cast<size_t>(j)];
      var[static_cast<size_t>(j)] += t * t;
    }
  std::vector<float> out(x.size());
  for (int j = 0; j < d; ++j) {
    const double sd = std::sqrt(var[static_cast<size_t>(j)] / static_cast<double>(rows.size()));
    const double inv = sd > 1e-12 ? 1.0 / sd : 0.0;
    for (int r = 0; r < n; ++r)
      out[static_cast<size_t>(r) * d + j] = static_cast<float>(
          (x[static_cast<size_t>(r) * d + j] - mean[static_cast<size_t>(j)]) * inv);
  }
  return out;
}

nn::Tensor gather_rows(const std::vector<float>& x, int d, const std::vector<int>& rows) {
  nn::Tensor t = nn::Tensor::empty({static_cast<int>(rows.size()), d});
  for (size_t i = 0; i < rows.size(); ++i)
    std::copy_n(x.data() + static_cast<size_t>(rows[i]) * d, d,
                t.data() + i * static_cast<size_t>(d));
  return t;
}

// Trains the probe; `step_loss(graph, out, rows)` builds the loss of a minibatch.
template <typename LossFn, typename EvalFn>
ProbeResult train_probe(const std::vector<float>& latents, int n, int d, int out_dim,
                        const ProbeConfig& cfg, LossFn loss_of, EvalFn score_of) {
  if (static_cast<int64_t>(latents.size()) != static_cast<int64_t>(n) * d)
    throw std::invalid_argument(
        "probe: latents hold " + std::to_string(latents.size()) +
        " values, expected n*d = " + std::to_string(static_cast<int64_t>(n) * d));
  const Split s = split(n, cfg.held_out_fraction, cfg.seed);
  const std::vector<float> x = standardise(latents, n, d, s.fit);
  nn::ParamStore store;
  std::vector<int> dims{d};
  dims.insert(dims.end(), cfg.hidden.begin(), cfg.hidden.end());
  dims.push_back(out_dim);
  nn::Mlp mlp(store, "probe", dims);
  std::vector<float> p = store.init_params(cfg.seed), none;
  nn::AdamW opt(store.params.total(), nn::AdamWConfig{});
  nn::CounterRng rng(cfg.seed, {0xb47c});
  std::vector<int> rows(static_cast<size_t>(cfg.batch));
  for (int it = 0; it < cfg.steps; ++it) {
    for (auto& r : rows) r = s.fit[rng.uniform_index(s.fit.size())];
    std::vector<float> g(p.size(), 0.f);
    nn::Graph gr(store, p.data(), g.data(), none.data(), nullptr, nn::Mode::kTrain);
    nn::Var out = mlp(gr, gr.constant(gather_rows(x, d, rows)));
    gr.backward(loss_of(gr, out, rows));
    opt.step(p.data(), g.data(), cfg.lr);
  }
  auto score = [&](const std::vector<int>& part) {
    nn::Graph gr(store, p.data(), nullptr, none.data(), nullptr, nn::Mode::kEval);
    return score_of(gr.value(mlp(gr, gr.constant(gather_rows(x, d, part)))), part);
  };
  ProbeResult r;
  r.held_out = score(s.held);
  r.fit = score(s.fit);
  r.n_fit = static_cast<int>(s.fit.size());
  r.n_held_out = static_cast<int>(s.held.size());
  return r;
}

}  // namespace

ProbeResult probe_discrete(const std::vector<float>& latents, int n, int d,
                           const std::vector<int>& labels, int num_actions,
                           const ProbeConfig& cfg) {
  if (num_actions <= 0) throw std::invalid_argument("probe: num_actions must be positive");
  if (static_cast<int>(labels.size()) != n)
    throw std::invalid_argument("probe: " + std::to_string(labels.size()) + " labels for " +
                                std::to_string(n) + " latents");
  for (int y : labels)
    if (y < 0 || y >= num_actions)
      throw std::invalid_argument("probe: label " + std::to_string(y) + " outside [0," +
                                  std::to_string(num_actions) + ")");
  auto loss = [&](nn::Graph& g, nn::Var out, const std::vector<int>& rows) {
    std::vector<int> y;
    for (int r : rows) y.push_back(labels[static_cast<size_t>(r)]);
    return nn::cross_entropy(g, out, y);
  };
  auto score = [&](const nn::Tensor& logits, const std::vector<int>& rows) {
    const std::vector<int> pred = nn::argmax_rows(logits);
    int ok = 0;
    for (size_t i = 0; i < rows.size(); ++i) ok += pred[i] == labels[static_cast<size_t>(rows[i])];
    return static_cast<double>(ok) / static_cast<double>(rows.size());
  };
  ProbeResult r = train_probe(latents, n, d, num_actions, cfg, loss, score);
  const Split s = split(n, cfg.held_out_fraction, cfg.seed);
  std::vector<int> count(static_cast<size_t>(num_actions), 0);
  for (int i : s.held) ++count[static_cast<size_t>(labels[static_cast<size_t>(i)])];
  int most = 0;
  for (int c : count) most = std::max(most, c);
  r.chance = static_cast<double>(most) / static_cast<double>(s.held.size());
  return r;
}

ProbeResult probe_continuous(const std::vector<float>& latents, int n, int d,
                             const std::vector<float>& targets, int a, const ProbeConfig& cfg) {
  if (static_cast<int64_t>(targets.size()) != static_cast<int64_t>(n) * a)
    throw std::invalid_argument("probe: targets hold " + std::to_string(targets.size()) +
                                " values, expected n*a");
  auto loss = [&](nn::Graph& g, nn::Var out, const std::vector<int>& rows) {
    return nn::mse_loss(g, out, g.constant(gather_rows(targets, a, rows)));
  };
  auto score = [&](const nn::Tensor& pred, const std::vector<int>& rows) {
    double s = 0.0;
    for (size_t i = 0; i < rows.size(); ++i)
      for (int j = 0; j < a; ++j) {
        const double t =
            pred[static_cast<int64_t>(i) * a + j] - targets[static_cast<size_t>(rows[i]) * a + j];
        s += t * t;
      }
    return s / static_cast<double>(rows.size() * static_cast<size_t>(a));
  };
  return train_probe(latents, n, d, a, cfg, loss, score);
}

}  // namespace laof::methods
