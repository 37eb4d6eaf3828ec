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

// Standardises x[n,d] with the per-dimension mean and std (mean, sd) of the fit set.
struct Standardiser {
  std::vector<double> mean, inv;
  Standardiser(const std::vector<float>& x, int n, int d)
      : mean(static_cast<size_t>(d), 0.0), inv(static_cast<size_t>(d), 0.0) {
    std::vector<double> var(static_cast<size_t>(d), 0.0);
    for (int r = 0; r < n; ++r)
      for (int j = 0; j < d; ++j) mean[static_cast<size_t>(j)] += x[static_cast<size_t>(r) * d + j];
    for (auto& m : mean) m /= static_cast<double>(n);
    for (int r = 0; r < n; ++r)
      for (int j = 0; j < d; ++j) {
        const double t = x[static_cast<size_t>(r) * d + j] - mean[static_cast<size_t>(j)];
        var[static_cast<size_t>(j)] += t * t;
      }
    for (int j = 0; j < d; ++j) {
      const double sd = std::sqrt(var[static_cast<size_t>(j)] / static_cast<double>(n));
      inv[static_cast<size_t>(j)] = sd > 1e-12 ? 1.0 / sd : 0.0;
    }
  }
  std::vector<float> operator()(const std::vector<float>& x, int n, int d) const {
    std::vector<float> out(x.size());
    for (int r = 0; r < n; ++r)
      for (int j = 0; j < d; ++j) {
        const size_t i = static_cast<size_t>(r) * d + j;
        out[i] =
            static_cast<float>((x[i] - mean[static_cast<size_t>(j)]) * inv[static_cast<size_t>(j)]);
      }
    return out;
  }
};

nn::Tensor gather_rows(const std::vector<float>& x, int d, const std::vector<int>& rows) {
  nn::Tensor t = nn::Tensor::empty({static_cast<int>(rows.size()), d});
  for (size_t i = 0; i < rows.size(); ++i)
    std::copy_n(x.data() + static_cast<size_t>(rows[i]) * d, d,
                t.data() + i * static_cast<size_t>(d));
  return t;
}

void check_set(const ProbeSet& s, int d, const char* which) {
  if (s.n < 1) throw std::invalid_argument(std::string("probe: the ") + which + " set is empty");
  if (static_cast<int64_t>(s.latents.size()) != static_cast<int64_t>(s.n) * d)
    throw std::invalid_argument(std::string("probe: the ") + which + " set's latents hold " +
                                std::to_string(s.latents.size()) + " values, expected n*d = " +
                                std::to_string(static_cast<int64_t>(s.n) * d));
}

// Trains the probe on `fit`; loss_of(graph, out, rows) builds a fit minibatch's loss and
// score_of(set, prediction) scores a whole set.
template <typename LossFn, typename ScoreFn>
ProbeResult train_probe(const ProbeSet& fit, const ProbeSet& score, int d, int out_dim,
                        const ProbeConfig& cfg, LossFn loss_of, ScoreFn score_of) {
  check_set(fit, d, "fit");
  check_set(score, d, "scored");
  if (cfg.batch < 1 || cfg.epochs < 0 || cfg.min_steps < 0)
    throw std::invalid_argument("probe: batch must be >= 1, epochs and min_steps >= 0");
  const Standardiser standardise(fit.latents, fit.n, d);
  const std::vector<float> xf = standardise(fit.latents, fit.n, d);
  const std::vector<float> xs = standardise(score.latents, score.n, d);
  nn::ParamStore store;
  std::vector<int> dims{d};
  dims.insert(dims.end(), cfg.hidden.begin(), cfg.hidden.end());
  dims.push_back(out_dim);
  nn::Mlp mlp(store, "probe", dims);
  std::vector<float> p = store.init_params(cfg.seed), none;
  nn::AdamW opt(store.params.total(), nn::AdamWConfig{});
  const int64_t steps = cfg.steps_for(fit.n);
  std::vector<int> perm(static_cast<size_t>(fit.n));
  size_t next = perm.size();  // position in the current epoch's permutation
  uint64_t epoch = 0;
  std::vector<int> rows;
  for (int64_t it = 0; it < steps; ++it) {
    rows.clear();
    while (static_cast<int>(rows.size()) < std::min(cfg.batch, fit.n)) {
      if (next == perm.size()) {  // a new epoch: a fresh permutation of the fit set
        for (int i = 0; i < fit.n; ++i) perm[static_cast<size_t>(i)] = i;
        nn::CounterRng rng(cfg.seed, {0xb47c, epoch++});
        for (size_t i = perm.size(); i > 1; --i) std::swap(perm[i - 1], perm[rng.uniform_index(i)]);
        next = 0;
      }
      rows.push_back(perm[next++]);
    }
    std::vector<float> g(p.size(), 0.f);
    nn::Graph gr(store, p.data(), g.data(), none.data(), nullptr, nn::Mode::kTrain);
    nn::Var out = mlp(gr, gr.constant(gather_rows(xf, d, rows)));
    gr.backward(loss_of(gr, out, rows));
    opt.step(p.data(), g.data(), cfg.lr);
  }
  auto predict = [&](const std::vector<float>& x, int n) {
    std::vector<int> all(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) all[static_cast<size_t>(i)] = i;
    nn::Graph gr(store, p.data(), nullptr, none.data(), nullptr, nn::Mode::kEval);
    return gr.value(mlp(gr, gr.constant(gather_rows(x, d, all))));
  };
  ProbeResult r;
  r.score = score_of(score, predict(xs, score.n));
  r.fit = score_of(fit, predict(xf, fit.n));
  r.n_fit = fit.n;
  r.n_score = score.n;
  r.steps = steps;
  return r;
}

void check_labels(const ProbeSet& s, int num_actions, const char* which) {
  if (static_cast<int>(s.labels.size()) != s.n)
    throw std::invalid_argument(std::string("probe: the ") + which + " set has " +
                                std::to_string(s.labels.size()) + " labels for " +
                                std::to_string(s.n) + " latents");
  for (int y : s.labels)
    if (y < 0 || y >= num_actions)
      throw std::invalid_argument(std::string("probe: ") + which + " label " + std::to_string(y) +
                                  " outside [0," + std::to_string(num_actions) + ")");
}

}  // namespace

int64_t ProbeConfig::steps_for(int64_t n_fit) const {
  const int64_t per_epoch = (n_fit + batch - 1) / std::max(1, batch);
  return std::max<int64_t>(min_steps, epochs * per_epoch);
}

ProbeResult probe_discrete(const ProbeSet& fit, const ProbeSet& score, int d, int num_actions,
                           const ProbeConfig& cfg) {
  if (num_actions <= 0) throw std::invalid_argument("probe: num_actions must be positive");
  check_labels(fit, num_actions, "fit");
  check_labels(score, num_actions, "scored");
  auto loss = [&](nn::Graph& g, nn::Var out, const std::vector<int>& rows) {
    std::vector<int> y;
    for (int r : rows) y.push_back(fit.labels[static_cast<size_t>(r)]);
    return nn::cross_entropy(g, out, y);
  };
  auto acc = [](const ProbeSet& s, const nn::Tensor& logits) {
    const std::vector<int> pred = nn::argmax_rows(logits);
    int ok = 0;
    for (int i = 0; i < s.n; ++i)
      ok += pred[static_cast<size_t>(i)] == s.labels[static_cast<size_t>(i)];
    return static_cast<double>(ok) / static_cast<double>(s.n);
  };
  ProbeResult r = train_probe(fit, score, d, num_actions, cfg, loss, acc);
  std::vector<int> count(static_cast<size_t>(num_actions), 0);
  for (int y : score.labels) ++count[static_cast<size_t>(y)];
  r.chance = static_cast<double>(*std::max_element(count.begin(), count.end())) /
             static_cast<double>(score.n);
  return r;
}

ProbeResult probe_continuous(const ProbeSet& fit, const ProbeSet& score, int d, int a,
                             const ProbeConfig& cfg) {
  for (const ProbeSet* s : {&fit, &score})
    if (static_cast<int64_t>(s->targets.size()) != static_cast<int64_t>(s->n) * a)
      throw std::invalid_argument(
          "probe: targets hold " + std::to_string(s->targets.size()) +
          " values, expected n*a = " + std::to_string(static_cast<int64_t>(s->n) * a));
  auto loss = [&](nn::Graph& g, nn::Var out, const std::vector<int>& rows) {
    return nn::mse_loss(g, out, g.constant(gather_rows(fit.targets, a, rows)));
  };
  auto mse = [a](const ProbeSet& s, const nn::Tensor& pred) {
    double sum = 0.0;
    for (int i = 0; i < s.n; ++i)
      for (int j = 0; j < a; ++j) {
        const double t =
            pred[static_cast<int64_t>(i) * a + j] - s.targets[static_cast<size_t>(i) * a + j];
        sum += t * t;
      }
    return sum / (static_cast<double>(s.n) * a);
  };
  return train_probe(fit, score, d, a, cfg, loss, mse);
}

}  // namespace laof::methods
