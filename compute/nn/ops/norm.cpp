#include "nn/ops/norm.h"

#include <cmath>
#include <memory>
#include <stdexcept>
#include <type_traits>
#include <vector>

namespace laof::nn {
namespace norm_detail {

// Per-channel sums over a shard, G channels at a time: channel ch0 + g of x [n, c, hw] is
// summed over b, then i, in that order (the order of one channel alone), into its own double;
// the G sums are independent chains, so they run side by side instead of one add latency per
// element. kind 0: sum of x; kind 1: sum of (x - mean[g])^2; kind 2: sum of dy (a) and of
// dy * xhat (b), with x = dy, y = xhat.
template <int G, int kKind>
void channel_sums(const float* x, const float* y, int n, int c, int64_t hw, int ch0,
                  const double* mean, double* a, double* b) {
  double sa[G] = {}, sb[G] = {};
  for (int bi = 0; bi < n; ++bi) {
    const int64_t base = (static_cast<int64_t>(bi) * c + ch0) * hw;
    const float* p = x + base;
    const float* q = y == nullptr ? nullptr : y + base;
    for (int64_t i = 0; i < hw; ++i) {
      for (int g = 0; g < G; ++g) {
        const float v = p[g * hw + i];
        if constexpr (kKind == 0) {
          sa[g] += v;
        } else if constexpr (kKind == 1) {
          const double d = v - mean[g];
          sa[g] += d * d;
        } else {
          sa[g] += v;
          sb[g] += static_cast<double>(v) * q[g * hw + i];
        }
      }
    }
  }
  for (int g = 0; g < G; ++g) {
    a[g] = sa[g];
    if (b != nullptr) b[g] = sb[g];
  }
}

// channel_sums for channels [0, c), in groups of 8, then 4, 2, 1; a and b are [c].
template <int kKind>
void all_channel_sums(const float* x, const float* y, int n, int c, int64_t hw, const double* mean,
                      double* a, double* b) {
  int ch = 0;
  auto run = [&](auto group) {
    constexpr int G = decltype(group)::value;
    for (; ch + G <= c; ch += G)
      channel_sums<G, kKind>(x, y, n, c, hw, ch, mean == nullptr ? nullptr : mean + ch, a + ch,
                             b == nullptr ? nullptr : b + ch);
  };
  run(std::integral_constant<int, 8>{});
  run(std::integral_constant<int, 4>{});
  run(std::integral_constant<int, 2>{});
  run(std::integral_constant<int, 1>{});
}

}  // namespace norm_detail

Var batch_norm2d(Graph& g, Var x, Var gamma, Var beta, const float* running_mean,
                 const float* running_var, float* stats_out, float eps) {
  const Tensor& xv = g.value(x);
  if (xv.rank() != 4)
    throw std::invalid_argument("batch_norm2d: x must be NCHW, got " + to_string(xv.shape()));
  const int n = xv.dim(0), c = xv.dim(1);
  const int64_t hw = static_cast<int64_t>(xv.dim(2)) * xv.dim(3);
  check_shape(g.value(gamma), {c}, "batch_norm2d gamma");
  check_shape(g.value(beta), {c}, "batch_norm2d beta");
  const bool train = g.training();
  const int64_t m = static_cast<int64_t>(n) * hw;
  if (train && m < 2) throw std::invalid_argument("batch_norm2d: need >= 2 values per channel");
  // xhat is kept for backward; inv_std per channel.
  Tensor xhat = Tensor::empty(xv.shape());
  auto inv_std = std::make_shared<std::vector<float>>(static_cast<size_t>(c));
  Tensor y = Tensor::empty(xv.shape());
  const float* gm = g.value(gamma).data();
  const float* bt = g.value(beta).data();
  std::vector<double> mean(train ? static_cast<size_t>(c) : 0), ss(mean.size());
  if (train) {
    norm_detail::all_channel_sums<0>(xv.data(), nullptr, n, c, hw, nullptr, mean.data(), nullptr);
    for (int ch = 0; ch < c; ++ch) mean[static_cast<size_t>(ch)] /= static_cast<double>(m);
    norm_detail::all_channel_sums<1>(xv.data(), nullptr, n, c, hw, mean.data(), ss.data(), nullptr);
  }
  for (int ch = 0; ch < c; ++ch) {
    float mu, var;
    if (train) {
      const size_t sc = static_cast<size_t>(ch);
      mu = static_cast<float>(mean[sc]);
      var = static_cast<float>(ss[sc] / static_cast<double>(m));
      if (stats_out) {
        stats_out[ch] += mu;
        stats_out[c + ch] += static_cast<float>(ss[sc] / static_cast<double>(m - 1));
      }
    } else {
      mu = running_mean[ch];
      var = running_var[ch];
    }
    const float is = 1.f / std::sqrt(var + eps);
    (*inv_std)[static_cast<size_t>(ch)] = is;
    for (int b = 0; b < n; ++b) {
      const int64_t base = (static_cast<int64_t>(b) * c + ch) * hw;
      const float* p = xv.data() + base;
      float* xh = xhat.data() + base;
      float* yp = y.data() + base;
      for (int64_t i = 0; i < hw; ++i) {
        xh[i] = (p[i] - mu) * is;
        yp[i] = gm[ch] * xh[i] + bt[ch];
      }
    }
  }
  return g.record(std::move(y), g.any_requires_grad({x, gamma, beta}),
                  [x, gamma, beta, xhat, inv_std, n, c, hw, m, train](Graph& gr, Var self) {
                    const float* dy = gr.grad(self).data();
                    const float* gm2 = gr.value(gamma).data();
                    bool fresh = false;  // every element of dx is written below
                    float* dx = gr.requires_grad(x) ? gr.grad_to_add(x, &fresh).data() : nullptr;
                    float* dg = gr.requires_grad(gamma) ? gr.grad(gamma).data() : nullptr;
                    float* db = gr.requires_grad(beta) ? gr.grad(beta).data() : nullptr;
                    std::vector<double> sums(static_cast<size_t>(2 * c));
                    norm_detail::all_channel_sums<2>(dy, xhat.data(), n, c, hw, nullptr,
                                                     sums.data(), sums.data() + c);
                    for (int ch = 0; ch < c; ++ch) {
                      const double sdy = sums[static_cast<size_t>(ch)];
                      const double sdyx = sums[static_cast<size_t>(c + ch)];
                      if (dg) dg[ch] += static_cast<float>(sdyx);
                      if (db) db[ch] += static_cast<float>(sdy);
                      if (!dx) continue;
                      const float k = gm2[ch] * (*inv_std)[static_cast<size_t>(ch)];
                      const float mdy = static_cast<float>(sdy / static_cast<double>(m));
                      const float mdyx = static_cast<float>(sdyx / static_cast<double>(m));
                      for (int b = 0; b < n; ++b) {
                        const int64_t base = (static_cast<int64_t>(b) * c + ch) * hw;
                        const float* dyb = dy + base;
                        const float* xhb = xhat.data() + base;
                        if (train) {
                          add_into(dx + base, fresh, hw,
                                   [&](int64_t i) { return k * (dyb[i] - mdy - xhb[i] * mdyx); });
                        } else {
                          add_into(dx + base, fresh, hw, [&](int64_t i) { return k * dyb[i]; });
                        }
                      }
                    }
                  });
}

Var layer_norm(Graph& g, Var x, Var gamma, Var beta, float eps) {
  const Tensor& xv = g.value(x);
  if (xv.rank() != 2)
    throw std::invalid_argument("layer_norm: x must be [N,D], got " + to_string(xv.shape()));
  const int n = xv.dim(0), d = xv.dim(1);
  check_shape(g.value(gamma), {d}, "layer_norm gamma");
  check_shape(g.value(beta), {d}, "layer_norm beta");
  Tensor xhat = Tensor::empty(xv.shape());
  auto inv_std = std::make_shared<std::vector<float>>(static_cast<size_t>(n));
  Tensor y = Tensor::empty(xv.shape());
  const float* gm = g.value(gamma).data();
  const float* bt = g.value(beta).data();
  for (int r = 0; r < n; ++r) {
    const float* p = xv.data() + static_cast<int64_t>(r) * d;
    double s = 0.0;
    for (int i = 0; i < d; ++i) s += p[i];
    const double mean = s / d;
    double ss = 0.0;
    for (int i = 0; i < d; ++i) ss += (p[i] - mean) * (p[i] - mean);
    const float is = 1.f / std::sqrt(static_cast<float>(ss / d) + eps);
    (*inv_std)[static_cast<size_t>(r)] = is;
    for (int i = 0; i < d; ++i) {
      const int64_t j = static_cast<int64_t>(r) * d + i;
      xhat[j] = static_cast<float>(p[i] - mean) * is;
      y[j] = gm[i] * xhat[j] + bt[i];
    }
  }
  return g.record(std::move(y), g.any_requires_grad({x, gamma, beta}),
                  [x, gamma, beta, xhat, inv_std, n, d](Graph& gr, Var self) {
                    const float* dy = gr.grad(self).data();
                    const float* gm2 = gr.value(gamma).data();
                    float* dg = gr.requires_grad(gamma) ? gr.grad(gamma).data() : nullptr;
                    float* db = gr.requires_grad(beta) ? gr.grad(beta).data() : nullptr;
                    float* dx = gr.requires_grad(x) ? gr.grad(x).data() : nullptr;
                    for (int r = 0; r < n; ++r) {
                      const int64_t base = static_cast<int64_t>(r) * d;
                      double s1 = 0.0, s2 = 0.0;
                      for (int i = 0; i < d; ++i) {
                        const float dxh = dy[base + i] * gm2[i];
                        s1 += dxh;
                        s2 += static_cast<double>(dxh) * xhat[base + i];
                        if (dg) dg[i] += dy[base + i] * xhat[base + i];
                        if (db) db[i] += dy[base + i];
                      }
                      if (!dx) continue;
                      const float m1 = static_cast<float>(s1 / d), m2 = static_cast<float>(s2 / d);
                      const float is = (*inv_std)[static_cast<size_t>(r)];
                      for (int i = 0; i < d; ++i)
                        dx[base + i] += is * (dy[base + i] * gm2[i] - m1 - xhat[base + i] * m2);
                    }
                  });
}

}  // namespace laof::nn
