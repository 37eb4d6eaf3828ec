// conv2d_forward / conv2d_backward: dispatch between the AVX-512 kernels (conv_simd.cpp) and
// the portable im2col + Eigen GEMM path implemented here (used when built without AVX-512).
#include "nn/kernels/conv.h"

// GCC 12's AVX-512 intrinsics (used by Eigen's packet math) self-initialise "undefined"
// vectors, which -Wuninitialized reports at -O1/-O2 (GCC bug 105593); the state below covers
// only the headers included here.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <Eigen/Core>
#pragma GCC diagnostic pop
#include <algorithm>
#include <cstring>
#if defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "nn/kernels/conv_detail.h"
#include "nn/kernels/flops.h"

namespace laof::nn::kernels {
namespace detail {
namespace {

// Range of output columns j whose input column j*s + v - p lies in [0, W).
inline void valid_range(int W, int OW, int s, int p, int v, int& lo, int& hi) {
  const int a = p - v;
  lo = a <= 0 ? 0 : (a + s - 1) / s;
  const int num = W - 1 + p - v;
  hi = num < 0 ? 0 : std::min(OW, num / s + 1);
  lo = std::min(lo, OW);
  hi = std::max(hi, lo);
}

#if defined(__AVX512F__)
// Rows of at most 16 outputs at stride 1 (the 8x8 and 4x4 levels of the U-Net and IMPALA):
// one masked load and store per output row instead of three library calls of a few floats.
// Masked-off lanes are neither read nor written (no fault), so src may point before the row.
inline __mmask16 bits(int lo, int hi) {  // lanes [lo, hi), 0 <= lo <= hi <= 16
  return static_cast<__mmask16>(((1u << hi) - 1u) & ~((1u << lo) - 1u));
}

void im2col_narrow(const float* x, const Conv2dGeom& g, int OH, int OW, float* col, long ld) {
  const int k = g.k, p = g.pad, H = g.h, W = g.w;
  const __mmask16 row = bits(0, OW);
  const __m512 zero = _mm512_setzero_ps();
  for (int c = 0; c < g.c_in; ++c) {
    for (int u = 0; u < k; ++u) {
      for (int v = 0; v < k; ++v) {
        float* dst = col + (static_cast<long>(c * k + u) * k + v) * ld;
        int jlo, jhi;
        valid_range(W, OW, 1, p, v, jlo, jhi);
        const __mmask16 valid = bits(jlo, jhi);
        for (int i = 0; i < OH; ++i, dst += OW) {
          const int si = i + u - p;
          if (si < 0 || si >= H) {
            _mm512_mask_storeu_ps(dst, row, zero);
            continue;
          }
          const float* src = x + (static_cast<long>(c) * H + si) * W + (v - p);
          _mm512_mask_storeu_ps(dst, row, _mm512_maskz_loadu_ps(valid, src));
        }
      }
    }
  }
}

// The adjoint of im2col_narrow for input rows of at most 16 (W <= 16): each row of dx is held
// in a register while every tap (u, v) adds its shifted col row into it, in the (u, v) order of
// col2im_add's loops, so each element receives the same additions in the same order (a masked
// add leaves the lanes a tap does not reach untouched), then the row is stored once.
void col2im_add_narrow(const float* col, long ld, const Conv2dGeom& g, int OH, int OW, float* dx) {
  const int k = g.k, p = g.pad, H = g.h, W = g.w;
  const __mmask16 row = bits(0, W);
  for (int c = 0; c < g.c_in; ++c) {
    for (int si = 0; si < H; ++si) {
      float* dst = dx + (static_cast<long>(c) * H + si) * W;
      __m512 acc = _mm512_maskz_loadu_ps(row, dst);
      for (int u = 0; u < k; ++u) {
        const int i = si - u + p;  // the output row whose tap u reads input row si
        if (i < 0 || i >= OH) continue;
        for (int v = 0; v < k; ++v) {
          int jlo, jhi;
          valid_range(W, OW, 1, p, v, jlo, jhi);
          // Lane q = j + v - p of dst takes col[(c,u,v)][i*OW + j] for j in [jlo, jhi).
          const __mmask16 lanes = bits(jlo + v - p, jhi + v - p);
          const float* src =
              col + (static_cast<long>(c * k + u) * k + v) * ld + static_cast<long>(i) * OW + p - v;
          acc = _mm512_mask_add_ps(acc, lanes, acc, _mm512_maskz_loadu_ps(lanes, src));
        }
      }
      _mm512_mask_storeu_ps(dst, row, acc);
    }
  }
}

// Same-size stride-1 planes whose rows divide a vector (W in {1, 2, 4, 8, 16}, H*W a multiple
// of 16: the 8x8 and 4x4 levels): 16 / W whole rows per vector, and a tap's 16 values are 16
// consecutive floats of the col row, masked where the row or the column falls outside.
constexpr int kMaxWholeRowsK = 16;  // the column masks of the taps are kept in an array

bool whole_rows_ok(const Conv2dGeom& g, int OH, int OW) {
  return g.stride == 1 && g.k <= kMaxWholeRowsK && OH == g.h && OW == g.w && g.w <= 16 &&
         16 % g.w == 0 && (g.h * g.w) % 16 == 0;
}

// Lanes L of a vector of rows [r0, r0 + 16/W) whose row r0 + L/W is in [0, H).
inline __mmask16 row_lanes(int r0, int H, int W) {
  const int R = 16 / W;
  return bits(std::clamp(-r0, 0, R) * W, std::clamp(H - r0, 0, R) * W);
}

// Lanes L whose column L % W + dc is in [0, W).
inline __mmask16 column_lanes(int W, int dc) {
  unsigned m = 0;
  for (int L = 0; L < 16; ++L) {
    const int c = L % W + dc;
    if (c >= 0 && c < W) m |= 1u << L;
  }
  return static_cast<__mmask16>(m);
}

// col2im_add there: 16 / W rows of dx per register, every tap (u, v) added in col2im_add's
// order where it reaches (output row and column inside the output), stored once. (The same
// layout for im2col measured slower than im2col_narrow on this machine: its 64-byte masked
// loads from the plane at column offsets v - p split cache lines.)
void col2im_add_whole_rows(const float* col, long ld, const Conv2dGeom& g, int OH, int OW,
                           float* dx) {
  const int k = g.k, p = g.pad, H = g.h, W = g.w, R = 16 / W;
  __mmask16 cols_of[kMaxWholeRowsK];
  for (int v = 0; v < k; ++v) cols_of[v] = column_lanes(W, p - v);
  for (int c = 0; c < g.c_in; ++c) {
    for (int si = 0; si < H; si += R) {
      float* dst = dx + (static_cast<long>(c) * H + si) * W;
      __m512 acc = _mm512_loadu_ps(dst);
      for (int u = 0; u < k; ++u) {
        const int i0 = si - u + p;  // the output row of lane 0
        const __mmask16 rows = row_lanes(i0, OH, W);
        if (rows == 0) continue;
        for (int v = 0; v < k; ++v) {
          const __mmask16 lanes = rows & cols_of[v];
          const float* src = col + (static_cast<long>(c * k + u) * k + v) * ld +
                             static_cast<long>(i0) * OW + (p - v);
          acc = _mm512_mask_add_ps(acc, lanes, acc, _mm512_maskz_loadu_ps(lanes, src));
        }
      }
      _mm512_storeu_ps(dst, acc);
    }
  }
}
#endif

}  // namespace

void im2col(const float* x, const Conv2dGeom& g, int OH, int OW, float* col, long ld) {
  const int k = g.k, s = g.stride, p = g.pad, H = g.h, W = g.w;
#if defined(__AVX512F__)
  if (s == 1 && OW <= 16) {
    im2col_narrow(x, g, OH, OW, col, ld);
    return;
  }
#endif
  for (int c = 0; c < g.c_in; ++c) {
    for (int u = 0; u < k; ++u) {
      for (int v = 0; v < k; ++v) {
        float* row = col + (static_cast<long>(c * k + u) * k + v) * ld;
        int jlo, jhi;
        valid_range(W, OW, s, p, v, jlo, jhi);
        for (int i = 0; i < OH; ++i) {
          float* dst = row + static_cast<long>(i) * OW;
          const int si = i * s + u - p;
          if (si < 0 || si >= H) {
            std::fill(dst, dst + OW, 0.0f);
            continue;
          }
          const float* src = x + (static_cast<long>(c) * H + si) * W + (v - p);
          std::fill(dst, dst + jlo, 0.0f);
          if (s == 1) {
            std::copy(src + jlo, src + jhi, dst + jlo);
          } else {
            for (int j = jlo; j < jhi; ++j) dst[j] = src[j * s];
          }
          std::fill(dst + jhi, dst + OW, 0.0f);
        }
      }
    }
  }
}

// Adjoint of im2col: dx[c, i*s+u-p, j*s+v-p] += col[(c*k+u)*k+v][i*OW+j].
void col2im_add(const float* col, long ld, const Conv2dGeom& g, int OH, int OW, float* dx) {
  const int k = g.k, s = g.stride, p = g.pad, H = g.h, W = g.w;
#if defined(__AVX512F__)
  if (whole_rows_ok(g, OH, OW)) {
    col2im_add_whole_rows(col, ld, g, OH, OW, dx);
    return;
  }
  if (s == 1 && OW <= 16 && W <= 16) {
    col2im_add_narrow(col, ld, g, OH, OW, dx);
    return;
  }
#endif
  for (int c = 0; c < g.c_in; ++c) {
    for (int u = 0; u < k; ++u) {
      for (int v = 0; v < k; ++v) {
        const float* row = col + (static_cast<long>(c * k + u) * k + v) * ld;
        int jlo, jhi;
        valid_range(W, OW, s, p, v, jlo, jhi);
        for (int i = 0; i < OH; ++i) {
          const int si = i * s + u - p;
          if (si < 0 || si >= H) continue;
          const float* src = row + static_cast<long>(i) * OW;
          float* dst = dx + (static_cast<long>(c) * H + si) * W + (v - p);
          if (s == 1) {
            for (int j = jlo; j < jhi; ++j) dst[j] += src[j];
          } else {
            for (int j = jlo; j < jhi; ++j) dst[j * s] += src[j];
          }
        }
      }
    }
  }
}

namespace {

using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using StridedMap = Eigen::Map<RowMat, 0, Eigen::OuterStride<>>;
using ConstStridedMap = Eigen::Map<const RowMat, 0, Eigen::OuterStride<>>;

struct GemmScratch {
  ScratchBuf col, tmp;
};
thread_local GemmScratch t_gemm;

// One convolution as batched GEMMs: the output size, the im2col columns of one image (P) and
// their rows (K), the strides between images of x and y, the images one GEMM takes (nb: enough
// columns for an efficient GEMM, but at most 8 MiB of im2col buffer), and this thread's scratch
// for them (tmp: c_out x nb*P, only when nb > 1).
struct GemmPlan {
  int OH, OW;
  long P, K, xs, ys;
  int nb;
  float* col;
  float* tmp;
};

GemmPlan gemm_plan(const Conv2dGeom& g) {
  GemmPlan q;
  q.OH = g.out_h(), q.OW = g.out_w();
  q.P = static_cast<long>(q.OH) * q.OW;
  q.K = static_cast<long>(g.c_in) * g.k * g.k;
  q.xs = static_cast<long>(g.c_in) * g.h * g.w;
  q.ys = g.c_out * q.P;
  long nb = (512 + q.P - 1) / q.P;
  const long cap = std::max<long>(1, (1L << 21) / std::max<long>(1, q.K * q.P));
  q.nb = static_cast<int>(std::max<long>(1, std::min<long>({nb, cap, static_cast<long>(g.n)})));
  q.col = t_gemm.col.get(static_cast<std::size_t>(q.K * q.P * q.nb));
  q.tmp = q.nb > 1 ? t_gemm.tmp.get(static_cast<std::size_t>(g.c_out * q.P * q.nb)) : nullptr;
  return q;
}

}  // namespace

void gemm_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                  bool accumulate) {
  const auto [OH, OW, P, K, xs, ys, nb, col, tmp] = gemm_plan(g);
  ConstStridedMap wm(w.w, g.c_out, K, Eigen::OuterStride<>(w.os));
  for (int i0 = 0; i0 < g.n; i0 += nb) {
    const int cnt = std::min(nb, g.n - i0);
    const long N = cnt * P;
    for (int j = 0; j < cnt; ++j) im2col(x + (i0 + j) * xs, g, OH, OW, col + j * P, N);
    ConstStridedMap cm(col, K, N, Eigen::OuterStride<>(N));
    if (cnt == 1) {
      StridedMap ym(y + i0 * ys, g.c_out, P, Eigen::OuterStride<>(P));
      if (accumulate) {
        ym.noalias() += wm * cm;
      } else {
        ym.noalias() = wm * cm;
      }
    } else {
      StridedMap tm(tmp, g.c_out, N, Eigen::OuterStride<>(N));
      tm.noalias() = wm * cm;
      for (int j = 0; j < cnt; ++j) {
        for (int o = 0; o < g.c_out; ++o) {
          const float* src = tmp + o * N + j * P;
          float* dst = y + (i0 + j) * ys + o * P;
          if (accumulate) {
            for (long q = 0; q < P; ++q) dst[q] += src[q];
          } else {
            std::copy(src, src + P, dst);
          }
        }
      }
    }
    if (!accumulate && b != nullptr) {
      for (int j = 0; j < cnt; ++j) {
        for (int o = 0; o < g.c_out; ++o) {
          float* dst = y + (i0 + j) * ys + o * P;
          const float bo = b[o];
          for (long q = 0; q < P; ++q) dst[q] += bo;
        }
      }
    }
  }
}

void gemm_backward(const Conv2dGeom& g, const float* x, WeightView w, const float* dy, float* dx,
                   float* dw, long dw_os) {
  if (dx == nullptr && dw == nullptr) return;
  const auto [OH, OW, P, K, xs, ys, nb, col, tmp] = gemm_plan(g);
  for (int i0 = 0; i0 < g.n; i0 += nb) {
    const int cnt = std::min(nb, g.n - i0);
    const long N = cnt * P;
    // dY for this batch as a [c_out, N] matrix.
    const float* dyb = dy + i0 * ys;
    if (cnt > 1) {
      for (int j = 0; j < cnt; ++j) {
        for (int o = 0; o < g.c_out; ++o) {
          const float* src = dy + (i0 + j) * ys + o * P;
          std::copy(src, src + P, tmp + o * N + j * P);
        }
      }
      dyb = tmp;
    }
    ConstStridedMap dym(dyb, g.c_out, N, Eigen::OuterStride<>(N));
    if (dw != nullptr) {
      for (int j = 0; j < cnt; ++j) im2col(x + (i0 + j) * xs, g, OH, OW, col + j * P, N);
      ConstStridedMap cm(col, K, N, Eigen::OuterStride<>(N));
      StridedMap dwm(dw, g.c_out, K, Eigen::OuterStride<>(dw_os));
      dwm.noalias() += dym * cm.transpose();
    }
    if (dx != nullptr) {
      ConstStridedMap wm(w.w, g.c_out, K, Eigen::OuterStride<>(w.os));
      StridedMap dcm(col, K, N, Eigen::OuterStride<>(N));
      dcm.noalias() = wm.transpose() * dym;
      for (int j = 0; j < cnt; ++j) col2im_add(col + j * P, N, g, OH, OW, dx + (i0 + j) * xs);
    }
  }
}

void bias_backward(int n, int c_out, long hw, const float* dy, float* db) {
  for (int i = 0; i < n; ++i) {
    for (int o = 0; o < c_out; ++o) {
      const float* src = dy + (static_cast<long>(i) * c_out + o) * hw;
      // 16 independent partial sums (vectorisable, fixed order => deterministic).
      float part[16] = {};
      long q = 0;
      for (; q + 16 <= hw; q += 16) {
        for (int l = 0; l < 16; ++l) part[l] += src[q + l];
      }
      for (int l = 0; q < hw; ++q, ++l) part[l] += src[q];
      float s = 0.0f;
      for (int l = 0; l < 16; ++l) s += part[l];
      db[o] += s;
    }
  }
}

void conv_forward_impl(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                       bool accumulate) {
  if (simd_available()) {
    simd_forward(g, x, w, b, y, accumulate);
  } else {
    gemm_forward(g, x, w, b, y, accumulate);
  }
}

void conv_backward_impl(const Conv2dGeom& g, const float* x, WeightView w, const float* dy,
                        float* dx, float* dw, long dw_os, float* db) {
  if (db != nullptr) bias_backward(g.n, g.c_out, static_cast<long>(g.out_h()) * g.out_w(), dy, db);
  if (dx == nullptr && dw == nullptr) return;
  if (simd_available()) {
    simd_backward(g, x, w, dy, dx, dw, dw_os);
  } else {
    gemm_backward(g, x, w, dy, dx, dw, dw_os);
  }
}

}  // namespace detail

namespace {
// 2 n c_out oh ow c_in k k: one dense pass of the convolution (flops.h).
uint64_t conv_flops(const Conv2dGeom& g, int c_in) {
  return 2ull * static_cast<uint64_t>(g.n) * static_cast<uint64_t>(g.c_out) *
         static_cast<uint64_t>(g.out_h()) * static_cast<uint64_t>(g.out_w()) *
         static_cast<uint64_t>(c_in) * static_cast<uint64_t>(g.k) * static_cast<uint64_t>(g.k);
}
}  // namespace

uint64_t conv2d_pass_flops(const Conv2dGeom& g, int c_in) {
  return conv_flops(g, c_in);
}

void conv2d_forward(const Conv2dGeom& g, const float* x, const float* w, const float* b, float* y) {
  add_flops(conv_flops(g, g.c_in));
  const detail::WeightView wv{w, static_cast<long>(g.c_in) * g.k * g.k};
  detail::conv_forward_impl(g, x, wv, b, y, false);
}

void conv2d_backward(const Conv2dGeom& g, const float* x, const float* w, const float* dy,
                     float* dx, float* dw, float* db, bool dx_uninitialised) {
  add_flops(conv_flops(g, g.c_in) * ((dx != nullptr ? 1u : 0u) + (dw != nullptr ? 1u : 0u)));
  const long os = static_cast<long>(g.c_in) * g.k * g.k;
  if (dx != nullptr && dx_uninitialised) {
    if (detail::simd_backward_data_overwrite(g, detail::WeightView{w, os}, dy, dx)) {
      dx = nullptr;  // done
    } else {
      std::memset(dx, 0, static_cast<size_t>(g.n) * g.c_in * g.h * g.w * sizeof(float));
    }
  }
  detail::conv_backward_impl(g, x, detail::WeightView{w, os}, dy, dx, dw, os, db);
}

}  // namespace laof::nn::kernels
