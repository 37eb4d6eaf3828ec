// Direct stride-1 convolution kernels with AVX-512 register tiles (no im2col).
//
// All three passes are written as a "stride-1 correlation over zero-padded planes":
//   out[m, r, c] (+)= sum_t W[t, m] * src_pad[toff[t] + r*Wp + c]
// where the taps t enumerate (input channel, u, v) and toff[t] = ch*plane + u*Wp + v.
//  * forward:        src = x padded by `pad`,        taps (c,u,v),  W[t,o] = w[o,c,u,v]
//  * backward data:  src = dy padded by `k-1-pad`,   taps (o,u,v),  W[t,c] = w[o,c,k-1-u,k-1-v]
//                    (a stride-1 "full" correlation with the flipped, transposed kernel)
//  * backward weight: dw[o,t] += sum_pixels dy[o,pixel] * src_pad[toff[t] + pixel offset]
// The output pixels are cut into 16-lane vectors along rows ("slots"); a register tile holds
// MR output channels x NV slots (forward) or MO output channels x KT taps (weight gradient).
#include <algorithm>
#include <array>
#include <utility>
#include <vector>

#include "nn/kernels/conv_detail.h"

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace laof::nn::kernels::detail {

#if defined(__AVX512F__)

namespace {

constexpr int kLanes = 16;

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

inline long round_up(long v, long m) { return (v + m - 1) / m * m; }

// Zero-padded copy of a [C, Hs, Ws] tensor laid out for a stride-1 k x k correlation.
struct PadPlan {
  int C = 0, Hs = 0, Ws = 0, k = 0, pad = 0;
  int OH = 0, OW = 0;  // correlation output size
  int Hp = 0;          // padded rows
  long Wp = 0;         // padded row stride (floats)
  long plane = 0;      // floats per channel plane
  bool flat = false;   // 1x1, no padding: each plane is treated as one row of Hs*Ws pixels
  bool direct_src = false;  // flat and 16-aligned sizes: read the source without copying
};

PadPlan make_pad_plan(int C, int Hs, int Ws, int k, int pad) {
  PadPlan p;
  p.C = C;
  p.Hs = Hs;
  p.Ws = Ws;
  p.k = k;
  p.pad = pad;
  p.OH = Hs + 2 * pad - k + 1;
  p.OW = Ws + 2 * pad - k + 1;
  p.flat = (k == 1 && pad == 0);
  if (p.flat) {
    const long hw = static_cast<long>(Hs) * Ws;
    p.Hp = 1;
    p.Wp = round_up(hw, kLanes);
    p.plane = p.Wp;
    p.OH = 1;
    p.OW = static_cast<int>(hw);
    p.direct_src = (hw % kLanes == 0);
  } else {
    p.Hp = Hs + 2 * pad;
    // A vector starting at output column j0 (multiple of 16) reads padded columns up to
    // j0 + 15 + k - 1: keep every such read inside the row.
    p.Wp = std::max<long>(Ws + 2 * pad, round_up(p.OW, kLanes) + k - 1);
    p.plane = round_up(p.Hp * p.Wp, kLanes);
  }
  return p;
}

void pad_copy(const PadPlan& p, const float* src, float* dst) {
  const long hw = static_cast<long>(p.Hs) * p.Ws;
  for (int c = 0; c < p.C; ++c) {
    const float* s = src + c * hw;
    float* d = dst + c * p.plane;
    if (p.flat) {
      std::copy(s, s + hw, d);
      std::fill(d + hw, d + p.plane, 0.0f);
      continue;
    }
    std::fill(d, d + p.pad * p.Wp, 0.0f);
    float* row = d + p.pad * p.Wp;
    for (int r = 0; r < p.Hs; ++r, row += p.Wp) {
      std::fill(row, row + p.pad, 0.0f);
      std::copy(s + static_cast<long>(r) * p.Ws, s + static_cast<long>(r + 1) * p.Ws, row + p.pad);
      std::fill(row + p.pad + p.Ws, row + p.Wp, 0.0f);
    }
    std::fill(row, d + p.plane, 0.0f);
  }
}

// One 16-lane vector of output pixels: offset into the padded source (top-left tap), offset
// into the dense output plane, valid-lane mask.
struct Slot {
  long ioff;
  long ooff;
  __mmask16 mask;
};

void make_slots(const PadPlan& p, std::vector<Slot>& slots) {
  slots.clear();
  for (int r = 0; r < p.OH; ++r) {
    for (int j = 0; j < p.OW; j += kLanes) {
      const int valid = std::min(kLanes, p.OW - j);
      const __mmask16 m = static_cast<__mmask16>((1u << valid) - 1u);
      slots.push_back(Slot{r * p.Wp + j, static_cast<long>(r) * p.OW + j, m});
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Forward-type register tile: MR output channels x NV slots.
constexpr int kNV[13] = {0, 8, 8, 8, 6, 5, 4, 3, 3, 3, 2, 2, 2};

template <int MR, int NV>
inline void fwd_tile(int T, const long* toff, const float* wp, const float* src, const Slot* s,
                     float* out, long ocs, const float* bias, bool accumulate) {
  __m512 acc[MR][NV];
  if (accumulate) {
    for (int m = 0; m < MR; ++m) {
      for (int q = 0; q < NV; ++q) acc[m][q] = _mm512_maskz_loadu_ps(s[q].mask, out + m * ocs + s[q].ooff);
    }
  } else {
    for (int m = 0; m < MR; ++m) {
      const __m512 b = bias != nullptr ? _mm512_set1_ps(bias[m]) : _mm512_setzero_ps();
      for (int q = 0; q < NV; ++q) acc[m][q] = b;
    }
  }
  const float* base[NV];
  for (int q = 0; q < NV; ++q) base[q] = src + s[q].ioff;
  for (int t = 0; t < T; ++t) {
    const long o = toff[t];
    __m512 xv[NV];
    for (int q = 0; q < NV; ++q) xv[q] = _mm512_loadu_ps(base[q] + o);
    for (int m = 0; m < MR; ++m) {
      const __m512 wb = _mm512_set1_ps(wp[m]);
      for (int q = 0; q < NV; ++q) acc[m][q] = _mm512_fmadd_ps(wb, xv[q], acc[m][q]);
    }
    wp += MR;
  }
  for (int m = 0; m < MR; ++m) {
    for (int q = 0; q < NV; ++q) _mm512_mask_storeu_ps(out + m * ocs + s[q].ooff, s[q].mask, acc[m][q]);
  }
}

template <int MR>
void fwd_block(int T, const long* toff, const float* wp, const float* src, const Slot* slots,
               int ns, float* out, long ocs, const float* bias, bool accumulate) {
  constexpr int NV = kNV[MR];
  int s0 = 0;
  for (; s0 + NV <= ns; s0 += NV) {
    fwd_tile<MR, NV>(T, toff, wp, src, slots + s0, out, ocs, bias, accumulate);
  }
  if (s0 < ns) {
    Slot tail[NV];
    for (int q = 0; q < NV; ++q) {
      tail[q] = s0 + q < ns ? slots[s0 + q] : Slot{slots[s0].ioff, slots[s0].ooff, 0};
    }
    fwd_tile<MR, NV>(T, toff, wp, src, tail, out, ocs, bias, accumulate);
  }
}

using FwdBlockFn = void (*)(int, const long*, const float*, const float*, const Slot*, int, float*,
                            long, const float*, bool);
constexpr FwdBlockFn kFwdBlock[13] = {nullptr,       fwd_block<1>,  fwd_block<2>, fwd_block<3>,
                                      fwd_block<4>,  fwd_block<5>,  fwd_block<6>, fwd_block<7>,
                                      fwd_block<8>,  fwd_block<9>,  fwd_block<10>, fwd_block<11>,
                                      fwd_block<12>};

struct Block {
  int o0, mr;
};

// Cuts `cout` output channels into register-tile blocks. Cost model per output vector and tap:
// the FMA count (MR*NV / 2 per cycle) or the loads ((MR+NV) / 2 per cycle), whichever binds,
// plus a per-block term for re-streaming the source.
void make_blocks(int cout, std::vector<Block>& blocks) {
  auto cost1 = [](int mr) {
    const double nv = kNV[mr];
    return std::max(mr * nv, mr + nv + 1.0) / nv + 0.75;
  };
  int best = 1;
  double best_cost = 1e300;
  for (int mr = 1; mr <= 12; ++mr) {
    const int full = cout / mr, rem = cout % mr;
    const double c = full * cost1(mr) + (rem ? cost1(rem) : 0.0);
    if (c < best_cost - 1e-9) {
      best_cost = c;
      best = mr;
    }
  }
  blocks.clear();
  for (int o0 = 0; o0 < cout; o0 += best) blocks.push_back(Block{o0, std::min(best, cout - o0)});
}

struct DirectScratch {
  ScratchBuf src, wpack;
  std::vector<long> toff;
  std::vector<Slot> slots;
  std::vector<Block> blocks;
};
thread_local DirectScratch t_direct;

// Runs out[img] (+)= correlation for every image. wval(o, t) gives the weight of output channel o
// and tap t (t = (ch*k + u)*k + v over the source channels).
template <class WVal>
void correlate(const PadPlan& p, int n, const float* src, long src_is, int cout, WVal wval,
               float* out, long out_is, const float* bias, bool accumulate) {
  DirectScratch& s = t_direct;
  const int kk = p.k * p.k;
  const int T = p.C * kk;
  s.toff.resize(static_cast<std::size_t>(T));
  for (int c = 0; c < p.C; ++c) {
    for (int u = 0; u < p.k; ++u) {
      for (int v = 0; v < p.k; ++v) s.toff[(c * p.k + u) * p.k + v] = c * p.plane + u * p.Wp + v;
    }
  }
  make_blocks(cout, s.blocks);
  float* wp = s.wpack.get(static_cast<std::size_t>(T) * cout);
  for (const Block& b : s.blocks) {
    float* dst = wp + static_cast<long>(b.o0) * T;
    for (int t = 0; t < T; ++t) {
      for (int m = 0; m < b.mr; ++m) dst[t * b.mr + m] = wval(b.o0 + m, t);
    }
  }
  make_slots(p, s.slots);
  const int ns = static_cast<int>(s.slots.size());
  const long ocs = static_cast<long>(p.OH) * p.OW;
  float* padded = p.direct_src ? nullptr : s.src.get(static_cast<std::size_t>(p.C * p.plane));
  for (int i = 0; i < n; ++i) {
    const float* in = src + i * src_is;
    if (!p.direct_src) {
      pad_copy(p, in, padded);
      in = padded;
    }
    float* o = out + i * out_is;
    for (const Block& b : s.blocks) {
      kFwdBlock[b.mr](T, s.toff.data(), wp + static_cast<long>(b.o0) * T, in, s.slots.data(), ns,
                      o + b.o0 * ocs, ocs, bias != nullptr ? bias + b.o0 : nullptr, accumulate);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Weight-gradient register tile: MO output channels x KT taps, reduced over many slots.

template <int MO, int KT>
inline void dw_tile(const long* toff, const float* src, const float* dy, long dycs,
                    const Slot* slots, int ns, float* res) {
  __m512 acc[MO][KT];
  for (int m = 0; m < MO; ++m) {
    for (int t = 0; t < KT; ++t) acc[m][t] = _mm512_setzero_ps();
  }
  long to[KT];
  for (int t = 0; t < KT; ++t) to[t] = toff[t];
  for (int i = 0; i < ns; ++i) {
    const Slot& s = slots[i];
    const float* xb = src + s.ioff;
    const float* db = dy + s.ooff;
    __m512 d[MO];
    for (int m = 0; m < MO; ++m) d[m] = _mm512_maskz_loadu_ps(s.mask, db + m * dycs);
    for (int t = 0; t < KT; ++t) {
      const __m512 xv = _mm512_loadu_ps(xb + to[t]);
      for (int m = 0; m < MO; ++m) acc[m][t] = _mm512_fmadd_ps(d[m], xv, acc[m][t]);
    }
  }
  for (int m = 0; m < MO; ++m) {
    for (int t = 0; t < KT; ++t) res[m * KT + t] = hsum(acc[m][t]);
  }
}

#ifndef DW_MO
#define DW_MO 4
#define DW_KT 6
#endif
constexpr int kDwMO = DW_MO, kDwKT = DW_KT;

// dw[m, t0 + t] += sum over slots for m < MO, t < nt (nt <= kDwKT).
template <int MO>
void dw_block(int t0, int nt, const long* toff, const float* src, const float* dy, long dycs,
              const Slot* slots, int ns, float* dw, long dw_os) {
  float res[MO * kDwKT];
  long to[kDwKT];
  for (int t = 0; t < kDwKT; ++t) to[t] = toff[t0 + std::min(t, nt - 1)];
  dw_tile<MO, kDwKT>(to, src, dy, dycs, slots, ns, res);
  for (int m = 0; m < MO; ++m) {
    for (int t = 0; t < nt; ++t) dw[m * dw_os + t0 + t] += res[m * kDwKT + t];
  }
}

using DwBlockFn = void (*)(int, int, const long*, const float*, const float*, long, const Slot*,
                           int, float*, long);
template <int... I>
constexpr auto make_dw_table(std::integer_sequence<int, I...>) {
  return std::array<DwBlockFn, sizeof...(I)>{dw_block<I + 1>...};
}
constexpr auto kDwBlock = make_dw_table(std::make_integer_sequence<int, kDwMO>{});

}  // namespace

bool direct_ok(const Conv2dGeom& g) {
  if (g.stride != 1 || g.pad > g.k - 1) return false;
  if (g.k == 1 && g.pad == 0) return static_cast<long>(g.h) * g.w >= 64;
  return g.out_w() >= 16 && g.w >= 16;
}

void direct_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                    bool accumulate) {
  const PadPlan p = make_pad_plan(g.c_in, g.h, g.w, g.k, g.pad);
  const long xs = static_cast<long>(g.c_in) * g.h * g.w;
  const long ys = static_cast<long>(g.c_out) * g.out_h() * g.out_w();
  auto wval = [&](int o, int t) { return w.w[o * w.os + t]; };
  correlate(p, g.n, x, xs, g.c_out, wval, y, ys, b, accumulate);
}

void direct_backward_data(const Conv2dGeom& g, WeightView w, const float* dy, float* dx) {
  const int k = g.k, kk = k * k;
  const PadPlan p = make_pad_plan(g.c_out, g.out_h(), g.out_w(), k, k - 1 - g.pad);
  const long dys = static_cast<long>(g.c_out) * g.out_h() * g.out_w();
  const long dxs = static_cast<long>(g.c_in) * g.h * g.w;
  // Tap t = (o*k + u)*k + v of the flipped kernel reads w[o, c, k-1-u, k-1-v].
  auto wval = [&](int c, int t) {
    const int o = t / kk, uv = t % kk;
    return w.w[o * w.os + c * kk + (kk - 1 - uv)];
  };
  correlate(p, g.n, dy, dys, g.c_in, wval, dx, dxs, nullptr, true);
}

void direct_backward_weight(const Conv2dGeom& g, const float* x, const float* dy, float* dw,
                            long dw_os) {
  DirectScratch& s = t_direct;
  const PadPlan p = make_pad_plan(g.c_in, g.h, g.w, g.k, g.pad);
  const int T = g.c_in * g.k * g.k;
  const long xs = static_cast<long>(g.c_in) * g.h * g.w;
  const long P = static_cast<long>(p.OH) * p.OW;
  const long ys = g.c_out * P;
  s.toff.resize(static_cast<std::size_t>(T));
  for (int c = 0; c < p.C; ++c) {
    for (int u = 0; u < p.k; ++u) {
      for (int v = 0; v < p.k; ++v) s.toff[(c * p.k + u) * p.k + v] = c * p.plane + u * p.Wp + v;
    }
  }
  std::vector<Slot> one;
  make_slots(p, one);
  const int ns1 = static_cast<int>(one.size());
  // Images per group: reduce over at least ~256 slots between horizontal reductions, within a
  // bounded padded-source buffer.
  const long img_floats = p.C * p.plane;
  int G = std::max(1, 256 / ns1);
  G = std::min<long>(G, std::max<long>(1, (1L << 18) / img_floats));
  G = std::min(G, g.n);
  float* padded = s.src.get(static_cast<std::size_t>(img_floats * G));
  for (int i0 = 0; i0 < g.n; i0 += G) {
    const int cnt = std::min(G, g.n - i0);
    s.slots.clear();
    for (int j = 0; j < cnt; ++j) {
      const float* in = x + (i0 + j) * xs;
      long base = j * img_floats;
      if (p.direct_src && cnt == 1) {
        base = 0;
      } else {
        pad_copy(p, in, padded + j * img_floats);
      }
      for (const Slot& sl : one) s.slots.push_back(Slot{sl.ioff + base, sl.ooff + j * ys, sl.mask});
    }
    const float* src = (p.direct_src && cnt == 1) ? x + i0 * xs : padded;
    const float* dyb = dy + i0 * ys;
    const int ns = static_cast<int>(s.slots.size());
    for (int t0 = 0; t0 < T; t0 += kDwKT) {
      const int nt = std::min(kDwKT, T - t0);
      for (int o0 = 0; o0 < g.c_out; o0 += kDwMO) {
        const int mo = std::min(kDwMO, g.c_out - o0);
        kDwBlock[mo - 1](t0, nt, s.toff.data(), src, dyb + o0 * P, P, s.slots.data(), ns,
                         dw + o0 * dw_os, dw_os);
      }
    }
  }
}

#else  // !__AVX512F__

bool direct_ok(const Conv2dGeom&) { return false; }
void direct_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                    bool accumulate) {
  gemm_forward(g, x, w, b, y, accumulate);
}
void direct_backward_data(const Conv2dGeom& g, WeightView w, const float* dy, float* dx) {
  gemm_backward(g, nullptr, w, dy, dx, nullptr, 0);
}
void direct_backward_weight(const Conv2dGeom& g, const float* x, const float* dy, float* dw,
                            long dw_os) {
  gemm_backward(g, x, WeightView{nullptr, 0}, dy, nullptr, dw, dw_os);
}

#endif

}  // namespace laof::nn::kernels::detail
