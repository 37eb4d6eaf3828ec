#include "nn/ops/ppo.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace laof::nn {

std::vector<float> log_softmax_rows(const Tensor& logits) {
  if (logits.rank() != 2)
    throw std::invalid_argument("log_softmax_rows: logits must be [N,A], got " +
                                to_string(logits.shape()));
  const int n = logits.dim(0), a = logits.dim(1);
  std::vector<float> out(static_cast<size_t>(n) * a);
  for (int r = 0; r < n; ++r) {
    const float* z = logits.data() + static_cast<int64_t>(r) * a;
    double m = z[0];
    for (int j = 1; j < a; ++j) m = std::max(m, static_cast<double>(z[j]));
    double se = 0.0;
    for (int j = 0; j < a; ++j) se += std::exp(z[j] - m);
    const double lse = std::log(se) + m;
    for (int j = 0; j < a; ++j)
      out[static_cast<size_t>(r) * a + j] = static_cast<float>(z[j] - lse);
  }
  return out;
}

Var ppo_loss(Graph& g, Var logits, Var value, const PpoTargets& t, const PpoLossConfig& c,
             PpoLossStats* stats) {
  const Tensor& z = g.value(logits);
  const Tensor& v = g.value(value);
  if (z.rank() != 2)
    throw std::invalid_argument("ppo_loss: logits must be [N,A], got " + to_string(z.shape()));
  const int n = z.dim(0), a = z.dim(1);
  if (v.size() != n)
    throw std::invalid_argument("ppo_loss: value " + to_string(v.shape()) + " for " +
                                std::to_string(n) + " rows");
  const size_t un = static_cast<size_t>(n);
  if (t.actions.size() != un || t.old_logp.size() != un || t.advantages.size() != un ||
      t.returns.size() != un)
    throw std::invalid_argument(
        "ppo_loss: targets of " + std::to_string(t.actions.size()) + "/" +
        std::to_string(t.old_logp.size()) + "/" + std::to_string(t.advantages.size()) + "/" +
        std::to_string(t.returns.size()) + " rows for " + std::to_string(n));
  if (n == 0) throw std::invalid_argument("ppo_loss: an empty batch");
  const std::vector<float> lp = log_softmax_rows(z);
  // Per row: d loss_n / d logp (policy term) and the entropy, for the backward pass.
  std::vector<float> dlogp(un), entropy(un);
  double pg = 0, vf = 0, ent = 0, kl = 0, clipped = 0;
  for (int r = 0; r < n; ++r) {
    const int act = t.actions[static_cast<size_t>(r)];
    if (act < 0 || act >= a)
      throw std::invalid_argument("ppo_loss: action " + std::to_string(act) + " at row " +
                                  std::to_string(r) + " is outside [0," + std::to_string(a) + ")");
    const float* l = lp.data() + static_cast<size_t>(r) * a;
    const double logp = l[act];
    const double ratio = std::exp(logp - t.old_logp[static_cast<size_t>(r)]);
    const double adv = t.advantages[static_cast<size_t>(r)];
    const double lo = 1.0 - c.clip, hi = 1.0 + c.clip;
    const double rc = std::clamp(ratio, lo, hi);
    const bool unclipped = ratio * adv <= rc * adv;
    pg -= unclipped ? ratio * adv : rc * adv;
    dlogp[static_cast<size_t>(r)] = unclipped ? static_cast<float>(-ratio * adv) : 0.f;
    const double dv = v[r] - t.returns[static_cast<size_t>(r)];
    vf += 0.5 * dv * dv;
    double h = 0;
    for (int j = 0; j < a; ++j) h -= std::exp(static_cast<double>(l[j])) * l[j];
    entropy[static_cast<size_t>(r)] = static_cast<float>(h);
    ent += h;
    kl += t.old_logp[static_cast<size_t>(r)] - logp;
    clipped += (ratio < lo || ratio > hi) ? 1.0 : 0.0;
  }
  if (stats) {
    stats->policy = pg / n;
    stats->value = vf / n;
    stats->entropy = ent / n;
    stats->approx_kl = kl / n;
    stats->clip_fraction = clipped / n;
  }
  const double loss = (pg + c.vf_coef * vf - c.ent_coef * ent) / n;
  const bool rg = g.requires_grad(logits) || g.requires_grad(value);
  return g.record(Tensor::full({1}, static_cast<float>(loss)), rg,
                  [logits, value, lp, dlogp, entropy, actions = t.actions, returns = t.returns, c,
                   n, a](Graph& gr, Var self) {
                    const float d = gr.grad(self)[0] / static_cast<float>(n);
                    if (gr.requires_grad(logits)) {
                      float* dz = gr.grad(logits).data();
                      for (int r = 0; r < n; ++r) {
                        const float* l = lp.data() + static_cast<size_t>(r) * a;
                        const int act = actions[static_cast<size_t>(r)];
                        const float gl = dlogp[static_cast<size_t>(r)];
                        const float h = entropy[static_cast<size_t>(r)];
                        for (int j = 0; j < a; ++j) {
                          const float p = std::exp(l[j]);
                          const float dpg = gl * ((j == act ? 1.f : 0.f) - p);
                          const float dh = -p * (l[j] + h);
                          dz[static_cast<int64_t>(r) * a + j] += d * (dpg - c.ent_coef * dh);
                        }
                      }
                    }
                    if (gr.requires_grad(value)) {
                      const float* vv = gr.value(value).data();
                      float* dv = gr.grad(value).data();
                      for (int r = 0; r < n; ++r)
                        dv[r] += d * c.vf_coef * (vv[r] - returns[static_cast<size_t>(r)]);
                    }
                  });
}

}  // namespace laof::nn
