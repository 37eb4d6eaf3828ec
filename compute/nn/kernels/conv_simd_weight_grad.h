// Weight-gradient engine of the AVX-512 convolution kernels, in two forms:
//
//  * GEMM form (DwAccumulator), output channels in the lanes:
//      C[t][lanes] += sum over pixel groups of  B_t(group) * A[group]
//    A packs dy pixel-group-major (a 16x16 in-register transpose); B_t(group) broadcasts source
//    value(s) of tap t. Small c_out (< 16) folds Q = 16/Cg consecutive pixels into the lanes
//    (lane q*Cg + oc), so that every lane does useful work; the Q partial sums are added at the
//    end. Reductions run over all pixels of all images in registers/L1; no horizontal sums.
//  * Pixel-lane form (dw_pixel_block), for few output channels: 16 partial sums per weight in a
//    "wide" buffer wd[o][t][16], reduced horizontally (hsum) once at the end.
//
// The drivers (conv_simd_direct.cpp, conv_simd_packed.cpp, conv_simd_transpose.cpp) call these;
// the register tiles are in conv_simd_weight_grad.cpp. Internal; AVX-512 only.
#pragma once

#if defined(__AVX512F__)
#include <immintrin.h>

#include "nn/kernels/conv_simd_common.h"

namespace laof::nn::kernels::detail::simd {

// Lane layout of the GEMM form: Cg output channels per vector, Q = 16/Cg consecutive pixels
// per group, OV vectors per group.
struct DwPlan {
  int Cg = 16, Q = 1, OV = 1;
};

// Accumulates dw over many calls of add(): each call contributes the pixels of `nrows` rows of
// OW pixels, row r of tap t at src[toff[t] + r*src_rs + pixel] and of dy at
// dy[o*dycs + r*dy_rs + pixel]. finish() adds the result into dw[o*dw_os + t].
// Uses per-thread scratch: one accumulator per thread at a time.
class DwAccumulator {
 public:
  DwAccumulator(int T, int c_out, int OW);

  // toff must have at least T entries; taps >= T (tile padding) reuse toff[0].
  void add(const float* src, const long* toff, long src_rs, const float* dy, long dycs, long dy_rs,
           int nrows);

  // dw[o*dw_os + t*dw_ts] += sum_q C[t][v*16 + q*Cg + oc]: a transpose, done in blocks of 16
  // taps so that C rows and dw rows are read/written in cache-friendly runs.
  void finish(float* dw, long dw_os, long dw_ts = 1) const;

 private:
  struct Scratch;
  static Scratch& s();
  int T_, c_out_, OW_;
  DwPlan pl_;
  int GR_ = 0, nvb_ = 0, rc_ = 1;
  long lda_ = 0, Tpad_ = 0;
  float* A_ = nullptr;
  float* C_ = nullptr;
  __m512i ctrl_;
};

// Taps per pixel-lane tile for MO (1..4) output channels; a wide buffer row needs room for
// T + kPixKT[1] taps (the last tile of a row is padded).
constexpr int kPixKT[5] = {0, 12, 10, 8, 6};

// Pixel-lane form: wd[m*wd_os + t*16 + lane] += sum over the ns slots of
// dy[m*dycs + slot output pixel] * src[toff[t] + slot source pixel], for the mo (1..4) output
// channels m and all T taps.
void dw_pixel_block(int mo, int T, const long* toff, const float* src, const float* dy, long dycs,
                    const Slot* slots, int ns, float* wd, long wd_os);

// Horizontal sum. GCC 12's _mm512_reduce_add_ps / _mm512_shuffle_f32x4 / _mm512_castps512_ps128
// use a self-initialised "undefined" vector that trips -Wuninitialized; the zero-masked forms
// with a full mask compile to the same instructions.
inline float hsum(__m512 a) {
  a = _mm512_add_ps(a, _mm512_maskz_shuffle_f32x4(0xFFFF, a, a, 0x4E));
  a = _mm512_add_ps(a, _mm512_maskz_shuffle_f32x4(0xFFFF, a, a, 0xB1));
  __m128 x = _mm512_maskz_extractf32x4_ps(0xF, a, 0);
  x = _mm_add_ps(x, _mm_movehl_ps(x, x));
  x = _mm_add_ss(x, _mm_shuffle_ps(x, x, 1));
  return _mm_cvtss_f32(x);
}

}  // namespace laof::nn::kernels::detail::simd

#endif  // __AVX512F__
