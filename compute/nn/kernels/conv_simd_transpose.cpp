// ConvTranspose2d(k=2, s=2) driver of the AVX-512 convolution kernels (conv_transpose.cpp calls
// it when simd_transpose_ok): Y'[(o,a,b), p] = sum_c wt[c, (o,a,b)] x[c, p] over the pixels p of
// x, with y[o, 2i+a, 2j+b] = Y'[(o,a,b), i*w+j] + bias[o], on the forward engine; backward gathers
// dY' (space-to-depth of dy): dx on the forward engine, dw on the GEMM form of the
// weight-gradient engine. Needs h*w % 16 == 0 (vectors never straddle images); the caller uses
// Eigen otherwise.
#include <algorithm>
#include <cstddef>
#include <optional>
#include <vector>

#include "nn/kernels/conv_detail.h"
#include "nn/kernels/conv_simd_forward.h"
#include "nn/kernels/conv_simd_weight_grad.h"

#if defined(__AVX512F__)

namespace laof::nn::kernels::detail {
namespace {

using simd::DwAccumulator;
using simd::FwdPlan;
using simd::kLanes;
using simd::lane_mask;
using simd::pack_weights;
using simd::run_fwd;
using simd::Slot;

struct TransposeScratch {
  FwdPlan fwd;
  ScratchBuf tmp, dyp;
  std::vector<Slot> slots;
  std::vector<long> toff;
};
thread_local TransposeScratch t_transpose;

// out[2j] = a[j] + bias, out[2j+1] = b[j] + bias for j < n (two-source permutes).
void interleave2(const float* a, const float* b, float bias, int n, float* out) {
  const __m512i lo = _mm512_set_epi32(23, 7, 22, 6, 21, 5, 20, 4, 19, 3, 18, 2, 17, 1, 16, 0);
  const __m512i hi = _mm512_set_epi32(31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8);
  const __m512 bv = _mm512_set1_ps(bias);
  for (int j = 0; j < n; j += kLanes) {
    const int valid = std::min(kLanes, n - j);
    const __mmask16 m = lane_mask(valid);
    const __m512 va = _mm512_add_ps(_mm512_maskz_loadu_ps(m, a + j), bv);
    const __m512 vb = _mm512_add_ps(_mm512_maskz_loadu_ps(m, b + j), bv);
    _mm512_mask_storeu_ps(out + 2 * j, lane_mask(2 * valid), _mm512_permutex2var_ps(va, lo, vb));
    if (valid > 8) {
      _mm512_mask_storeu_ps(out + 2 * j + kLanes, lane_mask(2 * valid - kLanes),
                            _mm512_permutex2var_ps(va, hi, vb));
    }
  }
}

// a[j] = in[2j], b[j] = in[2j+1] for j < n.
void deinterleave2(const float* in, int n, float* a, float* b) {
  const __m512i ev = _mm512_set_epi32(30, 28, 26, 24, 22, 20, 18, 16, 14, 12, 10, 8, 6, 4, 2, 0);
  const __m512i od = _mm512_set_epi32(31, 29, 27, 25, 23, 21, 19, 17, 15, 13, 11, 9, 7, 5, 3, 1);
  for (int j = 0; j < n; j += kLanes) {
    const int valid = std::min(kLanes, n - j);
    const __m512 v0 = _mm512_maskz_loadu_ps(lane_mask(2 * valid), in + 2 * j);
    const __m512 v1 =
        valid > 8 ? _mm512_maskz_loadu_ps(lane_mask(2 * valid - kLanes), in + 2 * j + kLanes)
                  : _mm512_setzero_ps();
    const __mmask16 m = lane_mask(valid);
    _mm512_mask_storeu_ps(a + j, m, _mm512_permutex2var_ps(v0, ev, v1));
    _mm512_mask_storeu_ps(b + j, m, _mm512_permutex2var_ps(v0, od, v1));
  }
}

// Images per batch: at least ~512 pixels for full register tiles, bounded panels.
int transpose_batch(int n, long P, int c_in, int c_out) {
  const long by_pixels = (512 + P - 1) / P;
  const long by_size = (256L << 10) / std::max<long>(1, (4L * c_out + c_in) * P);
  return static_cast<int>(std::clamp<long>(std::min(by_pixels, std::max<long>(1, by_size)), 1, n));
}

// Slots over images [0, cnt) of a batch: source offset img*src_is + p, output img*out_is + p.
void batch_slots(int cnt, long P, long src_is, long out_is, std::vector<Slot>& slots) {
  slots.clear();
  for (int j = 0; j < cnt; ++j) {
    for (long p = 0; p < P; p += kLanes)
      slots.push_back(Slot{j * src_is + p, j * out_is + p, 0xFFFF});
  }
}

}  // namespace

bool simd_transpose_ok(int h, int w) {
  return (static_cast<long>(h) * w) % kLanes == 0;
}

void simd_conv_transpose2x2_forward(int n, int c_in, int h, int w, int c_out, const float* x,
                                    const float* wt, const float* b, float* y) {
  TransposeScratch& s = t_transpose;
  const long P = static_cast<long>(h) * w, M = 4L * c_out;
  const long xs = c_in * P, ys = M * P;
  const int nb = transpose_batch(n, P, c_in, c_out);
  float* tmp = s.tmp.get(static_cast<std::size_t>(M * P * nb));
  s.fwd.T = c_in;
  s.fwd.toff.resize(static_cast<std::size_t>(c_in));
  for (int c = 0; c < c_in; ++c) s.fwd.toff[c] = c * P;
  int planned = -1;
  for (int i0 = 0; i0 < n; i0 += nb) {
    const int cnt = std::min(nb, n - i0);
    const long ld = cnt * P;
    if (planned != cnt) {
      batch_slots(cnt, P, xs, P, s.slots);
      if (planned < 0) {
        pack_weights(s.fwd, static_cast<int>(M), static_cast<int>(s.slots.size()),
                     [&](int m, int c) { return wt[c * M + m]; });
      }
      planned = cnt;
    }
    run_fwd(s.fwd, x + i0 * xs, s.slots.data(), static_cast<int>(s.slots.size()), tmp, ld, nullptr,
            false);
    // Depth-to-space: y[o, 2i+a, 2j+b] = tmp[(o*2+a)*2+b][j*P + i*w + jj] + bias[o].
    for (int j = 0; j < cnt; ++j) {
      for (int o = 0; o < c_out; ++o) {
        const float bo = b != nullptr ? b[o] : 0.0f;
        float* yo = y + (i0 + j) * ys + o * 4 * P;
        const float* r00 = tmp + (o * 4 + 0) * ld + j * P;
        const float* r01 = r00 + ld;
        const float* r10 = r01 + ld;
        const float* r11 = r10 + ld;
        for (int i = 0; i < h; ++i) {
          float* top = yo + (2L * i) * (2 * w);
          const long q = static_cast<long>(i) * w;
          interleave2(r00 + q, r01 + q, bo, w, top);
          interleave2(r10 + q, r11 + q, bo, w, top + 2 * w);
        }
      }
    }
  }
}

void simd_conv_transpose2x2_backward(int n, int c_in, int h, int w, int c_out, const float* x,
                                     const float* wt, const float* dy, float* dx, float* dw) {
  TransposeScratch& s = t_transpose;
  const long P = static_cast<long>(h) * w, M = 4L * c_out;
  const long xs = c_in * P, ys = M * P;
  const int nb = transpose_batch(n, P, c_in, c_out);
  float* dyp = s.dyp.get(static_cast<std::size_t>(M * P * nb + kLanes));
  std::fill(dyp + M * P * nb, dyp + M * P * nb + kLanes, 0.0f);
  // dw: lanes over the input channels (A = x), taps = the rows (o,a,b) of dY'. Pixel rows of
  // 64 when possible, else one row per image.
  const int row_px = P % 64 == 0 ? 64 : static_cast<int>(P);
  std::optional<DwAccumulator> acc;
  if (dw != nullptr) acc.emplace(static_cast<int>(M), c_in, row_px);
  int planned = -1;
  for (int i0 = 0; i0 < n; i0 += nb) {
    const int cnt = std::min(nb, n - i0);
    const long ld = cnt * P;
    // dY'[(o,a,b)][j*P + i*w + jj] = dy[o, 2i+a, 2jj+b]  (space-to-depth).
    for (int j = 0; j < cnt; ++j) {
      for (int o = 0; o < c_out; ++o) {
        const float* dyo = dy + (i0 + j) * ys + o * 4 * P;
        float* r00 = dyp + (o * 4 + 0) * ld + j * P;
        float* r01 = r00 + ld;
        float* r10 = r01 + ld;
        float* r11 = r10 + ld;
        for (int i = 0; i < h; ++i) {
          const float* top = dyo + (2L * i) * (2 * w);
          const long q = static_cast<long>(i) * w;
          deinterleave2(top, w, r00 + q, r01 + q);
          deinterleave2(top + 2 * w, w, r10 + q, r11 + q);
        }
      }
    }
    if (planned != cnt) {
      s.toff.resize(static_cast<std::size_t>(M));
      for (long t = 0; t < M; ++t) s.toff[t] = t * ld;
      if (dx != nullptr) {
        s.fwd.T = static_cast<int>(M);
        s.fwd.toff = s.toff;
        batch_slots(cnt, P, P, xs, s.slots);
        if (planned < 0) {
          pack_weights(s.fwd, c_in, static_cast<int>(s.slots.size()),
                       [&](int c, int t) { return wt[c * M + t]; });
        }
      }
      planned = cnt;
    }
    if (dw != nullptr) {
      if (row_px == P) {
        acc->add(dyp, s.toff.data(), P, x + i0 * xs, P, xs, cnt);
      } else {
        for (int j = 0; j < cnt; ++j) {
          acc->add(dyp + j * P, s.toff.data(), row_px, x + (i0 + j) * xs, P, row_px,
                   static_cast<int>(P / row_px));
        }
      }
    }
    if (dx != nullptr) {
      run_fwd(s.fwd, dyp, s.slots.data(), static_cast<int>(s.slots.size()), dx + i0 * xs, P,
              nullptr, true);
    }
  }
  // acc holds C[t = (o,a,b)][lanes over c]: dw[c*M + t].
  if (acc) acc->finish(dw, M, 1);
}

}  // namespace laof::nn::kernels::detail

#endif  // __AVX512F__
