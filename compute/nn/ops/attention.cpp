#include "nn/ops/attention.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <vector>

#include "nn/kernels/flops.h"

namespace laof::nn {
namespace {
// Plain loops, not Eigen: a precaution (not a measured difference) so that no result can
// depend on where the heap put a tensor, as Eigen's small products may choose a vectorised or
// scalar path from the operands' alignment. Every sum here runs over its index in order; the
// loops over the head's columns vectorise without changing any element's order of operations.

// out[r, :] += sum_j w(r, j) m[j, :] for strided [*, dh] rows m, w(r, j) = p[r j] (or p[j r]
// with transpose_p): y_h = P v_h, dv_h = P^T dy_h, dq_h = dA k_h, dk_h = dA^T q_h.
void rows_times(const float* p, int rows, int inner, const float* m, int ld_m, int dh, float* out,
                int ld_out, bool transpose_p) {
  for (int r = 0; r < rows; ++r) {
    float* o = out + static_cast<int64_t>(r) * ld_out;
    for (int j = 0; j < inner; ++j) {
      const float w = transpose_p ? p[static_cast<int64_t>(j) * rows + r]
                                  : p[static_cast<int64_t>(r) * inner + j];
      const float* mj = m + static_cast<int64_t>(j) * ld_m;
      for (int c = 0; c < dh; ++c) o[c] += w * mj[c];
    }
  }
}

// a[t s] = sum_c x[t c] y[s c] * scale for strided [T, dh] and [S, dh] blocks.
void dots(const float* x, int T, const float* y, int S, int ld, int dh, float scale, float* a) {
  for (int t = 0; t < T; ++t) {
    const float* xt = x + static_cast<int64_t>(t) * ld;
    for (int s = 0; s < S; ++s) {
      const float* ys = y + static_cast<int64_t>(s) * ld;
      float acc = 0.f;
      for (int c = 0; c < dh; ++c) acc += xt[c] * ys[c];
      a[static_cast<int64_t>(t) * S + s] = acc * scale;
    }
  }
}
}  // namespace

Var attention(Graph& g, Var q, Var k, Var v, int heads) {
  const Tensor& qv = g.value(q);
  const Tensor& kv = g.value(k);
  const Tensor& vv = g.value(v);
  if (qv.rank() != 3 || kv.rank() != 3 || vv.rank() != 3 || kv.shape() != vv.shape() ||
      qv.dim(0) != kv.dim(0) || qv.dim(2) != kv.dim(2))
    throw std::invalid_argument("attention: q " + to_string(qv.shape()) + ", k " +
                                to_string(kv.shape()) + ", v " + to_string(vv.shape()) +
                                " do not fit ([B,T,D], [B,S,D], [B,S,D])");
  const int B = qv.dim(0), T = qv.dim(1), S = kv.dim(1), D = qv.dim(2);
  if (heads < 1 || D % heads != 0)
    throw std::invalid_argument("attention: width " + std::to_string(D) + " is not a multiple of " +
                                std::to_string(heads) + " heads");
  if (S < 1) throw std::invalid_argument("attention: no keys (k " + to_string(kv.shape()) + ")");
  const int dh = D / heads;
  const float inv = 1.f / std::sqrt(static_cast<float>(dh));
  const uint64_t pass = 2ull * static_cast<uint64_t>(B) * static_cast<uint64_t>(T) *
                        static_cast<uint64_t>(S) * static_cast<uint64_t>(D);
  kernels::add_flops(2 * pass);
  // P for every (b, h): [B, heads, T, S].
  auto probs = std::make_shared<std::vector<float>>(static_cast<size_t>(B) * heads * T * S);
  Tensor y = Tensor::zeros({B, T, D});
  for (int b = 0; b < B; ++b) {
    for (int h = 0; h < heads; ++h) {
      const int64_t qo = static_cast<int64_t>(b) * T * D + h * dh;
      const int64_t ko = static_cast<int64_t>(b) * S * D + h * dh;
      float* P = probs->data() + (static_cast<int64_t>(b) * heads + h) * T * S;
      dots(qv.data() + qo, T, kv.data() + ko, S, D, dh, inv, P);
      for (int t = 0; t < T; ++t) {
        float* row = P + static_cast<int64_t>(t) * S;
        const float mx = *std::max_element(row, row + S);
        float sum = 0.f;
        for (int s = 0; s < S; ++s) {
          row[s] = std::exp(row[s] - mx);
          sum += row[s];
        }
        const float r = 1.f / sum;
        for (int s = 0; s < S; ++s) row[s] *= r;
      }
      rows_times(P, T, S, vv.data() + ko, D, dh, y.data() + qo, D, false);
    }
  }
  return g.record(
      std::move(y), g.any_requires_grad({q, k, v}),
      [q, k, v, probs, B, T, S, D, heads, dh, inv, pass](Graph& gr, Var self) {
        kernels::add_flops(4 * pass);
        const bool gq = gr.requires_grad(q), gk = gr.requires_grad(k), gv = gr.requires_grad(v);
        const float* dy = gr.grad(self).data();
        float* dq = gq ? gr.grad(q).data() : nullptr;
        float* dk = gk ? gr.grad(k).data() : nullptr;
        float* dv = gv ? gr.grad(v).data() : nullptr;
        std::vector<float> dA(static_cast<size_t>(T) * S);
        for (int b = 0; b < B; ++b) {
          for (int h = 0; h < heads; ++h) {
            const int64_t qo = static_cast<int64_t>(b) * T * D + h * dh;
            const int64_t ko = static_cast<int64_t>(b) * S * D + h * dh;
            const float* P = probs->data() + (static_cast<int64_t>(b) * heads + h) * T * S;
            if (gv) rows_times(P, S, T, dy + qo, D, dh, dv + ko, D, true);  // P^T dy
            if (!gq && !gk) continue;
            dots(dy + qo, T, gr.value(v).data() + ko, S, D, dh, 1.f, dA.data());  // dy v^T
            for (int t = 0; t < T; ++t) {
              const float* p = P + static_cast<int64_t>(t) * S;
              float* a = dA.data() + static_cast<int64_t>(t) * S;
              float dot = 0.f;
              for (int s = 0; s < S; ++s) dot += a[s] * p[s];
              for (int s = 0; s < S; ++s) a[s] = p[s] * (a[s] - dot) * inv;
            }
            if (gq) rows_times(dA.data(), T, S, gr.value(k).data() + ko, D, dh, dq + qo, D, false);
            if (gk) rows_times(dA.data(), S, T, gr.value(q).data() + qo, D, dh, dk + ko, D, true);
          }
        }
      });
}

}  // namespace laof::nn
