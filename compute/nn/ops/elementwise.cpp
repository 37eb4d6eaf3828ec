#include "nn/ops/elementwise.h"

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace laof::nn {

Var relu(Graph& g, Var x) {
  const Tensor& xv = g.value(x);
  Tensor y = Tensor::empty(xv.shape());
  const float* xp = xv.data();
  float* yp = y.data();
  for (int64_t i = 0, n = xv.size(); i < n; ++i) yp[i] = xp[i] > 0.f ? xp[i] : 0.f;
  return g.record(std::move(y), g.requires_grad(x), [x](Graph& gr, Var self) {
    const float* yv = gr.value(self).data();
    const float* dy = gr.grad(self).data();
    bool fresh;
    float* dx = gr.grad_to_add(x, &fresh).data();
    add_into(dx, fresh, gr.value(self).size(),
             [&](int64_t i) { return yv[i] > 0.f ? dy[i] : 0.f; });
  });
}

Var tanh_op(Graph& g, Var x) {
  const Tensor& xv = g.value(x);
  Tensor y = Tensor::empty(xv.shape());
  for (int64_t i = 0, n = xv.size(); i < n; ++i) y[i] = std::tanh(xv[i]);
  return g.record(std::move(y), g.requires_grad(x), [x](Graph& gr, Var self) {
    const float* yv = gr.value(self).data();
    const float* dy = gr.grad(self).data();
    bool fresh;
    float* dx = gr.grad_to_add(x, &fresh).data();
    add_into(dx, fresh, gr.value(self).size(),
             [&](int64_t i) { return dy[i] * (1.f - yv[i] * yv[i]); });
  });
}

Var scale(Graph& g, Var x, float a, float b) {
  const Tensor& xv = g.value(x);
  Tensor y = Tensor::empty(xv.shape());
  for (int64_t i = 0, n = xv.size(); i < n; ++i) y[i] = a * xv[i] + b;
  return g.record(std::move(y), g.requires_grad(x), [x, a](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    bool fresh;
    float* dx = gr.grad_to_add(x, &fresh).data();
    add_into(dx, fresh, gr.value(self).size(), [&](int64_t i) { return a * dy[i]; });
  });
}

namespace {
Var add_sub(Graph& g, Var x, Var y, float sign, const char* what) {
  const Tensor& xv = g.value(x);
  const Tensor& yv = g.value(y);
  if (xv.shape() != yv.shape())
    throw std::invalid_argument(std::string(what) + ": shapes " + to_string(xv.shape()) + " and " +
                                to_string(yv.shape()) + " differ");
  Tensor out = Tensor::empty(xv.shape());
  for (int64_t i = 0, n = xv.size(); i < n; ++i) out[i] = xv[i] + sign * yv[i];
  return g.record(std::move(out), g.any_requires_grad({x, y}), [x, y, sign](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    const int64_t n = gr.value(self).size();
    bool fresh;
    if (gr.requires_grad(x)) {
      float* dx = gr.grad_to_add(x, &fresh).data();
      add_into(dx, fresh, n, [&](int64_t i) { return dy[i]; });
    }
    if (gr.requires_grad(y)) {
      float* dz = gr.grad_to_add(y, &fresh).data();
      add_into(dz, fresh, n, [&](int64_t i) { return sign * dy[i]; });
    }
  });
}
}  // namespace

Var add(Graph& g, Var x, Var y) {
  return add_sub(g, x, y, 1.f, "add");
}
Var sub(Graph& g, Var x, Var y) {
  return add_sub(g, x, y, -1.f, "sub");
}

Var concat_channels(Graph& g, const std::vector<Var>& xs) {
  if (xs.empty()) throw std::invalid_argument("concat_channels: no inputs");
  const Tensor& first = g.value(xs[0]);
  if (first.rank() < 2) throw std::invalid_argument("concat_channels: rank must be >= 2");
  const int n = first.dim(0);
  const int64_t inner = first.size() / (n * static_cast<int64_t>(first.dim(1)));
  Shape out_shape = first.shape();
  int c_total = 0;
  bool rg = false;
  for (Var v : xs) {
    const Tensor& t = g.value(v);
    Shape s = t.shape();
    if (t.rank() != first.rank() || s[0] != n)
      throw std::invalid_argument("concat_channels: shape " + to_string(s) + " vs " +
                                  to_string(first.shape()));
    for (int d = 2; d < t.rank(); ++d)
      if (s[static_cast<size_t>(d)] != out_shape[static_cast<size_t>(d)])
        throw std::invalid_argument("concat_channels: spatial shape " + to_string(s) + " vs " +
                                    to_string(first.shape()));
    c_total += s[1];
    rg = rg || g.requires_grad(v);
  }
  out_shape[1] = c_total;
  Tensor y = Tensor::empty(out_shape);
  const int64_t out_stride = c_total * inner;
  int64_t c_off = 0;
  for (Var v : xs) {
    const Tensor& t = g.value(v);
    const int64_t chunk = t.dim(1) * inner;
    for (int b = 0; b < n; ++b)
      std::memcpy(y.data() + b * out_stride + c_off * inner, t.data() + b * chunk,
                  static_cast<size_t>(chunk) * sizeof(float));
    c_off += t.dim(1);
  }
  return g.record(std::move(y), rg, [xs, inner, out_stride, n](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    int64_t off = 0;
    for (Var v : xs) {
      const int64_t chunk = gr.value(v).dim(1) * inner;
      if (gr.requires_grad(v)) {
        bool fresh;  // every chunk of v's gradient is written
        float* dx = gr.grad_to_add(v, &fresh).data();
        for (int b = 0; b < n; ++b) {
          const float* src = dy + b * out_stride + off * inner;
          add_into(dx + b * chunk, fresh, chunk, [&](int64_t i) { return src[i]; });
        }
      }
      off += gr.value(v).dim(1);
    }
  });
}

Var broadcast_hw(Graph& g, Var z, int h, int w) {
  const Tensor& zv = g.value(z);
  if (zv.rank() != 2)
    throw std::invalid_argument("broadcast_hw: z must be [N,C], got " + to_string(zv.shape()));
  const int n = zv.dim(0), c = zv.dim(1);
  const int64_t hw = static_cast<int64_t>(h) * w;
  Tensor y = Tensor::empty({n, c, h, w});
  for (int64_t nc = 0; nc < static_cast<int64_t>(n) * c; ++nc) {
    float* dst = y.data() + nc * hw;
    for (int64_t i = 0; i < hw; ++i) dst[i] = zv[nc];
  }
  return g.record(std::move(y), g.requires_grad(z), [z, hw](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    Tensor& dz = gr.grad(z);
    for (int64_t nc = 0; nc < dz.size(); ++nc) {
      float s = 0.f;
      for (int64_t i = 0; i < hw; ++i) s += dy[nc * hw + i];
      dz[nc] += s;
    }
  });
}

Var slice_channels(Graph& g, Var x, int begin, int end) {
  const Tensor& xv = g.value(x);
  if (xv.rank() != 4 || begin < 0 || end > xv.dim(1) || begin >= end)
    throw std::invalid_argument("slice_channels: [" + std::to_string(begin) + "," +
                                std::to_string(end) + ") of " + to_string(xv.shape()));
  const int n = xv.dim(0), c = xv.dim(1);
  const int64_t hw = static_cast<int64_t>(xv.dim(2)) * xv.dim(3);
  const int w = end - begin;
  Tensor y = Tensor::empty({n, w, xv.dim(2), xv.dim(3)});
  for (int b = 0; b < n; ++b)
    std::memcpy(y.data() + static_cast<int64_t>(b) * w * hw,
                xv.data() + (static_cast<int64_t>(b) * c + begin) * hw,
                static_cast<size_t>(w * hw) * sizeof(float));
  return g.record(std::move(y), g.requires_grad(x), [x, n, c, hw, w, begin](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    float* dx = gr.grad(x).data();
    for (int b = 0; b < n; ++b) {
      const float* src = dy + static_cast<int64_t>(b) * w * hw;
      float* dst = dx + (static_cast<int64_t>(b) * c + begin) * hw;
      for (int64_t i = 0; i < w * hw; ++i) dst[i] += src[i];
    }
  });
}

Var reshape(Graph& g, Var x, Shape shape) {
  Tensor y = g.value(x).reshaped(std::move(shape));
  // The output shares storage with x: values are never written after recording.
  return g.record(std::move(y), g.requires_grad(x), [x](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    float* dx = gr.grad(x).data();
    for (int64_t i = 0, n = gr.value(self).size(); i < n; ++i) dx[i] += dy[i];
  });
}

Var flatten(Graph& g, Var x) {
  const Tensor& xv = g.value(x);
  const int n = xv.dim(0);
  return reshape(g, x, {n, static_cast<int>(xv.size() / (n == 0 ? 1 : n))});
}

Var weighted_sum(Graph& g, const std::vector<Var>& scalars, const std::vector<float>& weights) {
  if (scalars.size() != weights.size() || scalars.empty())
    throw std::invalid_argument("weighted_sum: need as many weights as scalars (and >= 1)");
  float total = 0.f;
  bool rg = false;
  for (size_t i = 0; i < scalars.size(); ++i) {
    const Tensor& t = g.value(scalars[i]);
    if (t.size() != 1) throw std::invalid_argument("weighted_sum: input is not a scalar");
    total += weights[i] * t[0];
    rg = rg || g.requires_grad(scalars[i]);
  }
  return g.record(Tensor::full({1}, total), rg, [scalars, weights](Graph& gr, Var self) {
    const float d = gr.grad(self)[0];
    for (size_t i = 0; i < scalars.size(); ++i)
      if (gr.requires_grad(scalars[i])) gr.grad(scalars[i])[0] += weights[i] * d;
  });
}

Var mean_all(Graph& g, Var x) {
  const Tensor& xv = g.value(x);
  double s = 0.0;
  for (int64_t i = 0; i < xv.size(); ++i) s += xv[i];
  const float inv = xv.size() > 0 ? 1.f / static_cast<float>(xv.size()) : 0.f;
  return g.record(Tensor::full({1}, static_cast<float>(s) * inv), g.requires_grad(x),
                  [x, inv](Graph& gr, Var self) {
                    const float d = gr.grad(self)[0] * inv;
                    Tensor& dx = gr.grad(x);
                    for (int64_t i = 0; i < dx.size(); ++i) dx[i] += d;
                  });
}

}  // namespace laof::nn
