#include "nn/ops/loss.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace laof::nn {

Var mse_loss(Graph& g, Var pred, Var target) {
  const Tensor& p = g.value(pred);
  const Tensor& t = g.value(target);
  if (p.shape() != t.shape())
    throw std::invalid_argument("mse_loss: prediction " + to_string(p.shape()) + " vs target " +
                                to_string(t.shape()));
  const int64_t n = p.size();
  double s = 0.0;
  for (int64_t i = 0; i < n; ++i) {
    const float d = p[i] - t[i];
    s += static_cast<double>(d) * d;
  }
  const float inv = n > 0 ? 1.f / static_cast<float>(n) : 0.f;
  return g.record(Tensor::full({1}, static_cast<float>(s / (n > 0 ? n : 1))),
                  g.any_requires_grad({pred, target}), [pred, target, inv](Graph& gr, Var self) {
                    const float k = 2.f * inv * gr.grad(self)[0];
                    const Tensor& pv = gr.value(pred);
                    const Tensor& tv = gr.value(target);
                    if (gr.requires_grad(pred)) {
                      float* dp = gr.grad(pred).data();
                      for (int64_t i = 0; i < pv.size(); ++i) dp[i] += k * (pv[i] - tv[i]);
                    }
                    if (gr.requires_grad(target)) {
                      float* dt = gr.grad(target).data();
                      for (int64_t i = 0; i < pv.size(); ++i) dt[i] -= k * (pv[i] - tv[i]);
                    }
                  });
}

Var cross_entropy(Graph& g, Var logits, const std::vector<int>& labels, float label_smoothing) {
  const Tensor& z = g.value(logits);
  if (z.rank() != 2)
    throw std::invalid_argument("cross_entropy: logits must be [N,K], got " + to_string(z.shape()));
  const int n = z.dim(0), k = z.dim(1);
  if (static_cast<int>(labels.size()) != n)
    throw std::invalid_argument("cross_entropy: " + std::to_string(labels.size()) + " labels for " +
                                std::to_string(n) + " rows");
  if (label_smoothing < 0.f || label_smoothing >= 1.f)
    throw std::invalid_argument("cross_entropy: label_smoothing must be in [0,1)");
  Tensor probs = Tensor::empty({n, k});
  double total = 0.0;
  const float off = label_smoothing / static_cast<float>(k);
  for (int r = 0; r < n; ++r) {
    const int y = labels[static_cast<size_t>(r)];
    if (y < 0 || y >= k)
      throw std::invalid_argument("cross_entropy: label " + std::to_string(y) + " at row " +
                                  std::to_string(r) + " is outside [0," + std::to_string(k) + ")");
    const float* zr = z.data() + static_cast<int64_t>(r) * k;
    float m = zr[0];
    for (int j = 1; j < k; ++j) m = std::max(m, zr[j]);
    double se = 0.0;
    for (int j = 0; j < k; ++j) se += std::exp(static_cast<double>(zr[j] - m));
    const double lse = std::log(se) + m;
    double row = 0.0;
    for (int j = 0; j < k; ++j) {
      const double q = off + (j == y ? 1.0 - label_smoothing : 0.0);
      row -= q * (zr[j] - lse);
      probs[static_cast<int64_t>(r) * k + j] = static_cast<float>(std::exp(zr[j] - lse));
    }
    total += row;
  }
  return g.record(Tensor::full({1}, static_cast<float>(total / n)), g.requires_grad(logits),
                  [logits, labels, probs, n, k, off, label_smoothing](Graph& gr, Var self) {
                    const float d = gr.grad(self)[0] / static_cast<float>(n);
                    float* dz = gr.grad(logits).data();
                    for (int r = 0; r < n; ++r)
                      for (int j = 0; j < k; ++j) {
                        const int64_t i = static_cast<int64_t>(r) * k + j;
                        const float q =
                            off +
                            (j == labels[static_cast<size_t>(r)] ? 1.f - label_smoothing : 0.f);
                        dz[i] += d * (probs[i] - q);
                      }
                  });
}

std::vector<int> argmax_rows(const Tensor& logits) {
  const int n = logits.dim(0), k = logits.dim(1);
  std::vector<int> out(static_cast<size_t>(n));
  for (int r = 0; r < n; ++r) {
    const float* zr = logits.data() + static_cast<int64_t>(r) * k;
    int best = 0;
    for (int j = 1; j < k; ++j)
      if (zr[j] > zr[best]) best = j;
    out[static_cast<size_t>(r)] = best;
  }
  return out;
}

}  // namespace laof::nn
