#include "nn/ops/norm.h"

#include <cmath>
#include <memory>
#include <stdexcept>
#include <vector>

namespace laof::nn {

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
  for (int ch = 0; ch < c; ++ch) {
    float mu, var;
    if (train) {
      double s = 0.0;
      for (int b = 0; b < n; ++b) {
        const float* p = xv.data() + (static_cast<int64_t>(b) * c + ch) * hw;
        for (int64_t i = 0; i < hw; ++i) s += p[i];
      }
      const double mean = s / static_cast<double>(m);
      double ss = 0.0;
      for (int b = 0; b < n; ++b) {
        const float* p = xv.data() + (static_cast<int64_t>(b) * c + ch) * hw;
        for (int64_t i = 0; i < hw; ++i) {
          const double d = p[i] - mean;
          ss += d * d;
        }
      }
      mu = static_cast<float>(mean);
      var = static_cast<float>(ss / static_cast<double>(m));
      if (stats_out) {
        stats_out[ch] += mu;
        stats_out[c + ch] += static_cast<float>(ss / static_cast<double>(m - 1));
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
                    float* dx = gr.requires_grad(x) ? gr.grad(x).data() : nullptr;
                    float* dg = gr.requires_grad(gamma) ? gr.grad(gamma).data() : nullptr;
                    float* db = gr.requires_grad(beta) ? gr.grad(beta).data() : nullptr;
                    for (int ch = 0; ch < c; ++ch) {
                      double sdy = 0.0, sdyx = 0.0;
                      for (int b = 0; b < n; ++b) {
                        const int64_t base = (static_cast<int64_t>(b) * c + ch) * hw;
                        for (int64_t i = 0; i < hw; ++i) {
                          sdy += dy[base + i];
                          sdyx += static_cast<double>(dy[base + i]) * xhat[base + i];
                        }
                      }
                      if (dg) dg[ch] += static_cast<float>(sdyx);
                      if (db) db[ch] += static_cast<float>(sdy);
                      if (!dx) continue;
                      const float k = gm2[ch] * (*inv_std)[static_cast<size_t>(ch)];
                      const float mdy = static_cast<float>(sdy / static_cast<double>(m));
                      const float mdyx = static_cast<float>(sdyx / static_cast<double>(m));
                      for (int b = 0; b < n; ++b) {
                        const int64_t base = (static_cast<int64_t>(b) * c + ch) * hw;
                        if (train) {
                          for (int64_t i = 0; i < hw; ++i)
                            dx[base + i] += k * (dy[base + i] - mdy - xhat[base + i] * mdyx);
                        } else {
                          for (int64_t i = 0; i < hw; ++i) dx[base + i] += k * dy[base + i];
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
