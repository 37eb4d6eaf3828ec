#include "nn/ops/tokens.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace laof::nn {
namespace {
void need_rank(const Tensor& t, int rank, const char* what, const char* layout) {
  if (t.rank() != rank)
    throw std::invalid_argument(std::string(what) + ": expects " + layout + ", got " +
                                to_string(t.shape()));
}

// y = x with axes 1 and 2 of [A,B,C,D] exchanged; also the backward of itself.
void swap12(const float* x, int A, int B, int C, int D, float* y, bool add) {
  for (int a = 0; a < A; ++a)
    for (int b = 0; b < B; ++b)
      for (int c = 0; c < C; ++c) {
        const float* src = x + ((static_cast<int64_t>(a) * B + b) * C + c) * D;
        float* dst = y + ((static_cast<int64_t>(a) * C + c) * B + b) * D;
        if (add) {
          for (int d = 0; d < D; ++d) dst[d] += src[d];
        } else {
          for (int d = 0; d < D; ++d) dst[d] = src[d];
        }
      }
}
}  // namespace

constexpr float kInvSqrt2 = 0.70710678118654752f;

Var gelu(Graph& g, Var x) {
  const Tensor& xv = g.value(x);
  Tensor y = Tensor::empty(xv.shape());
  for (int64_t i = 0, n = xv.size(); i < n; ++i)
    y[i] = 0.5f * xv[i] * (1.f + std::erf(xv[i] * kInvSqrt2));
  return g.record(std::move(y), g.requires_grad(x), [x](Graph& gr, Var self) {
    // d/dx x Phi(x) = Phi(x) + x phi(x), phi the standard normal density.
    constexpr float kInvSqrt2Pi = 0.39894228040143268f;
    const float* xv2 = gr.value(x).data();
    const float* dy = gr.grad(self).data();
    bool fresh;
    float* dx = gr.grad_to_add(x, &fresh).data();
    add_into(dx, fresh, gr.value(self).size(), [&](int64_t i) {
      const float xi = xv2[i];
      const float cdf = 0.5f * (1.f + std::erf(xi * kInvSqrt2));
      return dy[i] * (cdf + xi * kInvSqrt2Pi * std::exp(-0.5f * xi * xi));
    });
  });
}

Var tokens_from_map(Graph& g, Var x) {
  const Tensor& xv = g.value(x);
  need_rank(xv, 4, "tokens_from_map", "[N,C,H,W]");
  const int N = xv.dim(0), C = xv.dim(1), HW = xv.dim(2) * xv.dim(3);
  Tensor y = Tensor::empty({N, HW, C});
  swap12(xv.data(), N, C, HW, 1, y.data(), false);
  return g.record(std::move(y), g.requires_grad(x), [x, N, C, HW](Graph& gr, Var self) {
    swap12(gr.grad(self).data(), N, HW, C, 1, gr.grad(x).data(), true);
  });
}

Var swap_axes12(Graph& g, Var x) {
  const Tensor& xv = g.value(x);
  need_rank(xv, 4, "swap_axes12", "[A,B,C,D]");
  const int A = xv.dim(0), B = xv.dim(1), C = xv.dim(2), D = xv.dim(3);
  Tensor y = Tensor::empty({A, C, B, D});
  swap12(xv.data(), A, B, C, D, y.data(), false);
  return g.record(std::move(y), g.requires_grad(x), [x, A, B, C, D](Graph& gr, Var self) {
    swap12(gr.grad(self).data(), A, C, B, D, gr.grad(x).data(), true);
  });
}

Var add_broadcast(Graph& g, Var x, Var p) {
  const Tensor& xv = g.value(x);
  const Tensor& pv = g.value(p);
  if (xv.rank() < 1 || Shape(xv.shape().begin() + 1, xv.shape().end()) != pv.shape())
    throw std::invalid_argument("add_broadcast: p " + to_string(pv.shape()) +
                                " is not the trailing shape of x " + to_string(xv.shape()));
  const int N = xv.dim(0);
  const int64_t R = pv.size();
  Tensor y = Tensor::empty(xv.shape());
  for (int n = 0; n < N; ++n)
    for (int64_t r = 0; r < R; ++r) y[n * R + r] = xv[n * R + r] + pv[r];
  return g.record(std::move(y), g.any_requires_grad({x, p}), [x, p, N, R](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    if (gr.requires_grad(x)) {
      float* dx = gr.grad(x).data();
      for (int64_t i = 0; i < N * R; ++i) dx[i] += dy[i];
    }
    if (gr.requires_grad(p)) {
      float* dp = gr.grad(p).data();
      for (int n = 0; n < N; ++n)
        for (int64_t r = 0; r < R; ++r) dp[r] += dy[n * R + r];
    }
  });
}

Var add_to_tokens(Graph& g, Var x, Var z) {
  const Tensor& xv = g.value(x);
  const Tensor& zv = g.value(z);
  need_rank(xv, 3, "add_to_tokens", "x [N,T,D]");
  const int N = xv.dim(0), T = xv.dim(1), D = xv.dim(2);
  if (zv.shape() != Shape{N, D})
    throw std::invalid_argument("add_to_tokens: z " + to_string(zv.shape()) + " is not [" +
                                std::to_string(N) + "," + std::to_string(D) + "] for x " +
                                to_string(xv.shape()));
  Tensor y = Tensor::empty(xv.shape());
  for (int n = 0; n < N; ++n)
    for (int t = 0; t < T; ++t)
      for (int d = 0; d < D; ++d) {
        const int64_t i = (static_cast<int64_t>(n) * T + t) * D + d;
        y[i] = xv[i] + zv[static_cast<int64_t>(n) * D + d];
      }
  return g.record(std::move(y), g.any_requires_grad({x, z}), [x, z, N, T, D](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    if (gr.requires_grad(x)) {
      float* dx = gr.grad(x).data();
      for (int64_t i = 0; i < static_cast<int64_t>(N) * T * D; ++i) dx[i] += dy[i];
    }
    if (gr.requires_grad(z)) {
      float* dz = gr.grad(z).data();
      for (int n = 0; n < N; ++n)
        for (int t = 0; t < T; ++t)
          for (int d = 0; d < D; ++d)
            dz[static_cast<int64_t>(n) * D + d] += dy[(static_cast<int64_t>(n) * T + t) * D + d];
    }
  });
}

Var slice_tokens(Graph& g, Var x, int begin, int end) {
  const Tensor& xv = g.value(x);
  need_rank(xv, 3, "slice_tokens", "[N,T,D]");
  const int N = xv.dim(0), T = xv.dim(1), D = xv.dim(2);
  if (begin < 0 || end > T || begin >= end)
    throw std::invalid_argument("slice_tokens: [" + std::to_string(begin) + ", " +
                                std::to_string(end) + ") is not inside " + std::to_string(T) +
                                " tokens");
  const int L = end - begin;
  Tensor y = Tensor::empty({N, L, D});
  for (int n = 0; n < N; ++n)
    for (int64_t i = 0; i < static_cast<int64_t>(L) * D; ++i)
      y[(static_cast<int64_t>(n) * L) * D + i] = xv[(static_cast<int64_t>(n) * T + begin) * D + i];
  return g.record(std::move(y), g.requires_grad(x), [x, N, T, D, L, begin](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    float* dx = gr.grad(x).data();
    for (int n = 0; n < N; ++n)
      for (int64_t i = 0; i < static_cast<int64_t>(L) * D; ++i)
        dx[(static_cast<int64_t>(n) * T + begin) * D + i] +=
            dy[(static_cast<int64_t>(n) * L) * D + i];
  });
}

Var concat_tokens(Graph& g, const std::vector<Var>& xs) {
  if (xs.empty()) throw std::invalid_argument("concat_tokens: nothing to concatenate");
  const Tensor& x0 = g.value(xs[0]);
  need_rank(x0, 3, "concat_tokens", "[N,T,D]");
  const int N = x0.dim(0), D = x0.dim(2);
  std::vector<int> lengths;
  int T = 0;
  bool rg = false;
  for (Var v : xs) {
    const Tensor& t = g.value(v);
    if (t.rank() != 3 || t.dim(0) != N || t.dim(2) != D)
      throw std::invalid_argument("concat_tokens: " + to_string(t.shape()) + " does not fit " +
                                  to_string(x0.shape()));
    lengths.push_back(t.dim(1));
    T += t.dim(1);
    rg = rg || g.requires_grad(v);
  }
  Tensor y = Tensor::empty({N, T, D});
  for (int n = 0; n < N; ++n) {
    int at = 0;
    for (size_t i = 0; i < xs.size(); ++i) {
      const int64_t len = static_cast<int64_t>(lengths[i]) * D;
      const float* src = g.value(xs[i]).data() + n * len;
      float* dst = y.data() + (static_cast<int64_t>(n) * T + at) * D;
      for (int64_t j = 0; j < len; ++j) dst[j] = src[j];
      at += lengths[i];
    }
  }
  return g.record(std::move(y), rg, [xs, lengths, N, T, D](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    int at = 0;
    for (size_t i = 0; i < xs.size(); ++i) {
      const int64_t len = static_cast<int64_t>(lengths[i]) * D;
      if (gr.requires_grad(xs[i])) {
        float* dx = gr.grad(xs[i]).data();
        for (int n = 0; n < N; ++n)
          for (int64_t j = 0; j < len; ++j)
            dx[n * len + j] += dy[(static_cast<int64_t>(n) * T + at) * D + j];
      }
      at += lengths[i];
    }
  });
}

namespace {
// The element of tokens [N, h*w, C*p*p] that unpatchify puts at pixel (n, c, y, x).
inline int64_t patch_source(int n, int c, int y, int x, int C, int p, int h, int w) {
  const int i = y / p, u = y % p, j = x / p, v = x % p;
  return (static_cast<int64_t>(n) * h * w + static_cast<int64_t>(i) * w + j) * C * p * p +
         (static_cast<int64_t>(c) * p + u) * p + v;
}
}  // namespace

Var unpatchify(Graph& g, Var x, int channels, int patch, int height, int width) {
  const Tensor& xv = g.value(x);
  need_rank(xv, 3, "unpatchify", "[N,h*w,C*p*p]");
  const int N = xv.dim(0), C = channels, p = patch, h = height, w = width;
  if (p < 1 || xv.dim(1) != h * w || xv.dim(2) != C * p * p)
    throw std::invalid_argument("unpatchify: tokens " + to_string(xv.shape()) + " are not [N," +
                                std::to_string(h * w) + "," + std::to_string(C * p * p) + "] for " +
                                std::to_string(C) + " channels in " + std::to_string(h) + "x" +
                                std::to_string(w) + " patches of " + std::to_string(p));
  const int H = h * p, W = w * p;
  Tensor y = Tensor::empty({N, C, H, W});
  int64_t o = 0;
  for (int n = 0; n < N; ++n)
    for (int c = 0; c < C; ++c)
      for (int yy = 0; yy < H; ++yy)
        for (int xx = 0; xx < W; ++xx) y[o++] = xv[patch_source(n, c, yy, xx, C, p, h, w)];
  return g.record(std::move(y), g.requires_grad(x), [x, N, C, p, h, w, H, W](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    float* dx = gr.grad(x).data();
    int64_t o2 = 0;
    for (int n = 0; n < N; ++n)
      for (int c = 0; c < C; ++c)
        for (int yy = 0; yy < H; ++yy)
          for (int xx = 0; xx < W; ++xx) dx[patch_source(n, c, yy, xx, C, p, h, w)] += dy[o2++];
  });
}

}  // namespace laof::nn
