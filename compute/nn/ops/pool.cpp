#include "nn/ops/pool.h"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>
#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace laof::nn {
namespace pool_detail {

// The first maximum of a window in row-major scan order: the first element, then each later
// one that is strictly greater (so a NaN never replaces a number, as in the scan it replaces).
// Written as selects, not branches: the comparisons of pooled activations are unpredictable.
struct Window {
  float best;
  int idx;
};

inline void take(Window& m, const float* xp, int at) {
  const float val = xp[at];
  const bool gt = val > m.best;
  m.best = gt ? val : m.best;
  m.idx = gt ? at : m.idx;
}

// A window with ulo..uhi x vlo..vhi inside the plane (uhi > ulo, vhi > vlo).
inline Window window_max_any(const float* xp, int w, int ulo, int uhi, int vlo, int vhi) {
  Window m{xp[ulo * w + vlo], ulo * w + vlo};
  for (int u = ulo; u < uhi; ++u)
    for (int v = u == ulo ? vlo + 1 : vlo; v < vhi; ++v) take(m, xp, u * w + v);
  return m;
}

// A K x K window entirely inside the plane.
template <int K>
inline Window window_max(const float* xp, int w, int ulo, int vlo) {
  const int at = ulo * w + vlo;
  Window m{xp[at], at};
  for (int v = 1; v < K; ++v) take(m, xp, at + v);
  for (int u = 1; u < K; ++u)
    for (int v = 0; v < K; ++v) take(m, xp, at + u * w + v);
  return m;
}

#if defined(__AVX512F__)
inline __mmask16 lane_bits(int lo, int hi) {  // lanes [lo, hi) of 16, clamped
  lo = std::clamp(lo, 0, 16);
  hi = std::clamp(hi, lo, 16);
  return static_cast<__mmask16>(((1u << hi) - 1u) & ~((1u << lo) - 1u));
}

// One output row i of a plane at stride 2 (every pool of the models), 16 outputs per vector.
// Each lane runs window_max_any's scan: taps in row-major order, the first tap inside the
// plane taken, then each strictly greater one (an ordered compare: false on NaN, as `>`).
// Lane j of tap (r, e0 + 2j) comes from two masked loads of the 32 floats from column e0 and
// an even-element permute; masked-off lanes are not read.
void pool_row_stride2(const float* xp, int h, int w, int k, int pad, int i, int ow, float* yrow,
                      int* arow) {
  // The even floats of two vectors; also lane j's column offset 2j.
  const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  for (int j0 = 0; j0 < ow; j0 += 16) {
    const __mmask16 out = lane_bits(0, ow - j0);
    __m512 best = _mm512_setzero_ps();
    __m512i idx = _mm512_setzero_si512();
    __mmask16 have = 0;
    for (int u = 0; u < k; ++u) {
      const int r = 2 * i - pad + u;
      if (r < 0 || r >= h) continue;
      const float* xr = xp + static_cast<int64_t>(r) * w;
      for (int v = 0; v < k; ++v) {
        const int e0 = 2 * j0 - pad + v;  // the input column of lane 0
        // Floats t of [e0, e0 + 32) inside the row: t in [tlo, thi).
        const int tlo = std::max(0, -e0), thi = std::clamp(w - e0, 0, 32);
        const __mmask16 load_lo = lane_bits(tlo, thi), load_hi = lane_bits(tlo - 16, thi - 16);
        const __m512 a = _mm512_permutex2var_ps(_mm512_maskz_loadu_ps(load_lo, xr + e0), even,
                                                _mm512_maskz_loadu_ps(load_hi, xr + e0 + 16));
        // Lane j is a tap of its window when its column e0 + 2j is inside the row.
        const __mmask16 valid = out & lane_bits((tlo + 1) / 2, (thi + 1) / 2);
        const __mmask16 gt = _mm512_mask_cmp_ps_mask(valid & have, a, best, _CMP_GT_OQ);
        const __mmask16 take = static_cast<__mmask16>((valid & ~have) | gt);
        best = _mm512_mask_mov_ps(best, take, a);
        idx =
            _mm512_mask_mov_epi32(idx, take, _mm512_add_epi32(_mm512_set1_epi32(r * w + e0), even));
        have = static_cast<__mmask16>(have | valid);
      }
    }
    _mm512_mask_storeu_ps(yrow + j0, out, best);
    if (arow != nullptr) _mm512_mask_storeu_epi32(arow + j0, out, idx);
  }
}
#endif

}  // namespace pool_detail

Var max_pool2d(Graph& g, Var x, int k, int stride, int pad) {
  const Tensor& xv = g.value(x);
  if (xv.rank() != 4)
    throw std::invalid_argument("max_pool2d: x must be NCHW, got " + to_string(xv.shape()));
  if (k <= 0 || stride <= 0 || pad < 0 || 2 * pad > k)
    throw std::invalid_argument("max_pool2d: bad k/stride/pad");
  using namespace pool_detail;
  const int n = xv.dim(0), c = xv.dim(1), h = xv.dim(2), w = xv.dim(3);
  const int oh = (h + 2 * pad - k) / stride + 1, ow = (w + 2 * pad - k) / stride + 1;
  if (oh <= 0 || ow <= 0) throw std::invalid_argument("max_pool2d: input too small");
  Tensor y = Tensor::empty({n, c, oh, ow});
  const bool rg = g.requires_grad(x);
  // argmax[i] = index within the input plane of the chosen element for output i.
  auto argmax = std::make_shared<std::vector<int>>(rg ? static_cast<size_t>(y.size()) : 0);
  for (int64_t plane = 0; plane < static_cast<int64_t>(n) * c; ++plane) {
    const float* xp = xv.data() + plane * h * w;
    float* yp = y.data() + plane * oh * ow;
    int* ap = rg ? argmax->data() + plane * oh * ow : nullptr;
#if defined(__AVX512F__)
    if (stride == 2) {
      for (int i = 0; i < oh; ++i)
        pool_row_stride2(xp, h, w, k, pad, i, ow, yp + i * ow, ap ? ap + i * ow : nullptr);
      continue;
    }
#endif
    for (int i = 0; i < oh; ++i) {
      const int r0 = i * stride - pad;
      const int ulo = std::max(r0, 0), uhi = std::min(r0 + k, h);
      for (int j = 0; j < ow; ++j) {
        const int c0 = j * stride - pad;
        const int vlo = std::max(c0, 0), vhi = std::min(c0 + k, w);
        Window m = k == 3 && uhi - ulo == 3 && vhi - vlo == 3 ? window_max<3>(xp, w, ulo, vlo)
                   : k == 2 && uhi - ulo == 2 && vhi - vlo == 2
                       ? window_max<2>(xp, w, ulo, vlo)
                       : window_max_any(xp, w, ulo, uhi, vlo, vhi);
        yp[i * ow + j] = m.best;
        if (ap) ap[i * ow + j] = m.idx;
      }
    }
  }
  const int64_t in_plane = static_cast<int64_t>(h) * w, out_plane = static_cast<int64_t>(oh) * ow;
  return g.record(std::move(y), rg, [x, argmax, in_plane, out_plane](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    float* dx = gr.grad(x).data();
    const int64_t planes = gr.value(self).size() / out_plane;
    for (int64_t p = 0; p < planes; ++p)
      for (int64_t i = 0; i < out_plane; ++i)
        dx[p * in_plane + (*argmax)[static_cast<size_t>(p * out_plane + i)]] +=
            dy[p * out_plane + i];
  });
}

}  // namespace laof::nn
