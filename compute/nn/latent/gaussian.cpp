#include "nn/latent/gaussian.h"

#include <cmath>
#include <stdexcept>

namespace laof::nn {

Var slice_cols(Graph& g, Var x, int begin, int end) {
  const Tensor& xv = g.value(x);
  if (xv.rank() != 2 || begin < 0 || end > xv.dim(1) || begin >= end)
    throw std::invalid_argument("slice_cols: [" + std::to_string(begin) + "," +
                                std::to_string(end) + ") of " + to_string(xv.shape()));
  const int n = xv.dim(0), d = xv.dim(1), w = end - begin;
  Tensor y = Tensor::empty({n, w});
  for (int r = 0; r < n; ++r)
    for (int j = 0; j < w; ++j)
      y[static_cast<int64_t>(r) * w + j] = xv[static_cast<int64_t>(r) * d + begin + j];
  return g.record(std::move(y), g.requires_grad(x), [x, n, d, w, begin](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    float* dx = gr.grad(x).data();
    for (int r = 0; r < n; ++r)
      for (int j = 0; j < w; ++j)
        dx[static_cast<int64_t>(r) * d + begin + j] += dy[static_cast<int64_t>(r) * w + j];
  });
}

Var gaussian_sample(Graph& g, Var mu, Var logvar, const Tensor& noise) {
  const Tensor& m = g.value(mu);
  const Tensor& lv = g.value(logvar);
  check_shape(lv, m.shape(), "gaussian_sample logvar");
  check_shape(noise, m.shape(), "gaussian_sample noise");
  Tensor z = Tensor::empty(m.shape());
  Tensor sd = Tensor::empty(m.shape());
  for (int64_t i = 0; i < m.size(); ++i) {
    sd[i] = std::exp(0.5f * lv[i]);
    z[i] = m[i] + noise[i] * sd[i];
  }
  return g.record(std::move(z), g.any_requires_grad({mu, logvar}),
                  [mu, logvar, noise, sd](Graph& gr, Var self) {
                    const float* dz = gr.grad(self).data();
                    const int64_t n = gr.value(self).size();
                    if (gr.requires_grad(mu)) {
                      float* d = gr.grad(mu).data();
                      for (int64_t i = 0; i < n; ++i) d[i] += dz[i];
                    }
                    if (gr.requires_grad(logvar)) {
                      float* d = gr.grad(logvar).data();
                      for (int64_t i = 0; i < n; ++i) d[i] += dz[i] * noise[i] * 0.5f * sd[i];
                    }
                  });
}

Var kl_standard_normal(Graph& g, Var mu, Var logvar) {
  const Tensor& m = g.value(mu);
  const Tensor& lv = g.value(logvar);
  check_shape(lv, m.shape(), "kl logvar");
  if (m.rank() != 2) throw std::invalid_argument("kl: mu must be [N,D]");
  const int n = m.dim(0);
  double s = 0.0;
  for (int64_t i = 0; i < m.size(); ++i)
    s += -0.5 *
         (1.0 + lv[i] - static_cast<double>(m[i]) * m[i] - std::exp(static_cast<double>(lv[i])));
  const float inv_n = n > 0 ? 1.f / static_cast<float>(n) : 0.f;
  return g.record(Tensor::full({1}, static_cast<float>(s) * inv_n),
                  g.any_requires_grad({mu, logvar}), [mu, logvar, inv_n](Graph& gr, Var self) {
                    const float k = gr.grad(self)[0] * inv_n;
                    const Tensor& m2 = gr.value(mu);
                    const Tensor& lv2 = gr.value(logvar);
                    if (gr.requires_grad(mu)) {
                      float* d = gr.grad(mu).data();
                      for (int64_t i = 0; i < m2.size(); ++i) d[i] += k * m2[i];
                    }
                    if (gr.requires_grad(logvar)) {
                      float* d = gr.grad(logvar).data();
                      for (int64_t i = 0; i < m2.size(); ++i)
                        d[i] += k * 0.5f * (std::exp(lv2[i]) - 1.f);
                    }
                  });
}

GaussianHead::GaussianHead(ParamStore& s, const std::string& name, int in, int dim_)
    : proj(s, name + ".proj", in, 2 * dim_), dim(dim_) {}

GaussianOutput GaussianHead::operator()(Graph& g, Var h, const Tensor& noise) const {
  GaussianOutput o;
  Var p = proj(g, h);
  o.mu = slice_cols(g, p, 0, dim);
  o.logvar = slice_cols(g, p, dim, 2 * dim);
  o.z = g.training() ? gaussian_sample(g, o.mu, o.logvar, noise) : o.mu;
  o.kl = kl_standard_normal(g, o.mu, o.logvar);
  return o;
}

}  // namespace laof::nn
