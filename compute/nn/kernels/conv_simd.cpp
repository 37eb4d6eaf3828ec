// AVX-512 convolution kernels: register-tiled correlations without a GEMM library.
//
// Two engines do all the arithmetic:
//
//  * Forward engine ("correlation over a tap table"):
//      out[m, pixel] (+)= sum_t W[t, m] * src[toff[t] + ioff(pixel)]
//    A register tile holds MR output channels x NV vectors of 16 output pixels ("slots"); the
//    inner loop over taps t loads NV source vectors and broadcasts MR weights (MR*NV FMAs).
//    It computes the forward pass (taps = (c,u,v) over the zero-padded input) and the data
//    gradient (taps = (o,u,v) over the zero-padded dy with the flipped, transposed kernel), and
//    on the packed path (below) the GEMMs against an im2col panel.
//
//  * Weight-gradient engine (GEMM with output channels in the lanes):
//      C[t][lanes] += sum over pixel groups of  B_t(group) * A[group]
//    A packs dy pixel-group-major (a 16x16 in-register transpose); B_t(group) broadcasts source
//    value(s) of tap t. Small c_out (< 16) folds Q = 16/Cg consecutive pixels into the lanes
//    (lane q*Cg + oc), so that every lane does useful work; the Q partial sums are added at the
//    end. Reductions run over all pixels of all images in registers/L1; no horizontal sums.
//
// Drivers:
//  * direct (stride 1, pad <= k-1, output rows >= 16 wide, or 1x1 without padding): the engines
//    read zero-padded copies of x / dy directly (tap offsets c*plane + u*Wp + v); no im2col.
//  * packed (everything else: small images, stride != 1, pad > k-1): im2col of a batch of
//    images into a flat [K, N] panel (N = images*pixels, zero-padded to a multiple of 64),
//    then the same engines with toff[t] = t*ld. dx = col2im(W^T dY).
//
// Determinism: loop orders and blockings depend only on the geometry; no threads, no atomics.
#include <algorithm>
#include <optional>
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

inline long round_up(long v, long m) {
  return (v + m - 1) / m * m;
}

inline __mmask16 lane_mask(long valid) {
  return valid >= kLanes ? static_cast<__mmask16>(0xFFFF)
                         : static_cast<__mmask16>((1u << valid) - 1u);
}

// Compile-time loop: f(std::integral_constant<int, I>) for I = 0..N-1. Register tiles index
// their accumulator arrays only with these constants; with plain loops GCC 12 sometimes keeps
// the array in memory (late SRA runs before the loops are unrolled) and stores every
// accumulator back to the stack on each iteration.
// The loop bodies are lambdas marked LAOF_INLINE: they must be inlined before SRA runs.
#define LAOF_INLINE __attribute__((always_inline))
template <int N, class F>
inline LAOF_INLINE void static_for(F&& f) {
  [&]<int... I>(std::integer_sequence<int, I...>) LAOF_INLINE {
    (f(std::integral_constant<int, I>{}), ...);
  }
  (std::make_integer_sequence<int, N>{});
}

// Forces v into a register: stops GCC from folding a load into every FMA that uses it as a
// memory operand (which turns one load per tile column into one load per FMA).
inline LAOF_INLINE void keep_in_register(__m512& v) {
  __asm__("" : "+v"(v));
}

// =============================================================================================
// Zero-padded source planes for stride-1 correlations.

struct PadPlan {
  int C = 0, Hs = 0, Ws = 0, k = 0, pad = 0;
  int OH = 0, OW = 0;       // correlation output as OH rows of OW pixels
  int Hp = 0;               // padded rows
  long Wp = 0;              // padded row stride (floats)
  long plane = 0;           // floats per channel plane
  bool flat = false;        // 1x1 without padding: the plane is a flat run of Hs*Ws pixels
  bool direct_src = false;  // flat and 16-aligned: read the source in place, no copy
};

PadPlan make_pad_plan(int C, int Hs, int Ws, int k, int pad) {
  PadPlan p;
  p.C = C;
  p.Hs = Hs;
  p.Ws = Ws;
  p.k = k;
  p.pad = pad;
  p.flat = (k == 1 && pad == 0);
  if (p.flat) {
    const long hw = static_cast<long>(Hs) * Ws;
    // View the flat plane as rows of 64 pixels when possible (bounded chunks for dW).
    if (hw % 64 == 0) {
      p.OH = static_cast<int>(hw / 64);
      p.OW = 64;
    } else {
      p.OH = 1;
      p.OW = static_cast<int>(hw);
    }
    p.Hp = p.OH;
    p.Wp = p.OW;
    p.plane = round_up(hw, kLanes);
    p.direct_src = (hw % kLanes == 0);
  } else {
    p.OH = Hs + 2 * pad - k + 1;
    p.OW = Ws + 2 * pad - k + 1;
    p.Hp = Hs + 2 * pad;
    // A vector at output column j0 (multiple of 16) reads padded columns up to j0 + 15 + k - 1:
    // keep every such read inside the row.
    p.Wp = std::max<long>(Ws + 2 * pad, round_up(p.OW, kLanes) + k - 1);
    p.plane = round_up(p.Hp * p.Wp, kLanes);
  }
  return p;
}

// Floats to allocate for one padded image (a little slack for 4-float B loads past the end).
long padded_floats(const PadPlan& p) {
  return p.C * p.plane + kLanes;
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
  std::fill(dst + p.C * p.plane, dst + padded_floats(p), 0.0f);
}

// Tap offsets for a k x k correlation over C padded planes: t = (c*k + u)*k + v.
void pad_taps(const PadPlan& p, std::vector<long>& toff) {
  toff.resize(static_cast<std::size_t>(p.C) * p.k * p.k);
  for (int c = 0; c < p.C; ++c) {
    for (int u = 0; u < p.k; ++u) {
      for (int v = 0; v < p.k; ++v) toff[(c * p.k + u) * p.k + v] = c * p.plane + u * p.Wp + v;
    }
  }
}

// =============================================================================================
// Forward engine.

// One 16-lane vector of output pixels: offset of its first pixel in the source (for tap
// offset 0), offset in the output (channel 0), valid-lane mask.
struct Slot {
  long ioff;
  long ooff;
  __mmask16 mask;
};

void pad_slots(const PadPlan& p, std::vector<Slot>& slots) {
  slots.clear();
  for (int r = 0; r < p.OH; ++r) {
    for (int j = 0; j < p.OW; j += kLanes) {
      slots.push_back(Slot{r * p.Wp + j, static_cast<long>(r) * p.OW + j, lane_mask(p.OW - j)});
    }
  }
}

// Register tile shapes: NV vectors for MR output channels (MR*NV + min(MR,NV) + 1 <= 32 zmm).
constexpr int kNV[13] = {0, 8, 8, 8, 6, 5, 4, 3, 3, 3, 2, 2, 2};

template <int MR, int NV>
inline void fwd_tile(int T, const long* toff, const float* wp, const float* src, const Slot* s,
                     float* out, long ocs, const float* bias, bool accumulate) {
  __m512 acc[MR][NV];
  if (accumulate) {
    static_for<MR>([&](auto m) LAOF_INLINE {
      static_for<NV>([&](auto q) LAOF_INLINE {
        acc[m][q] = _mm512_maskz_loadu_ps(s[q].mask, out + m * ocs + s[q].ooff);
      });
    });
  } else {
    static_for<MR>([&](auto m) LAOF_INLINE {
      const __m512 b = bias != nullptr ? _mm512_set1_ps(bias[m]) : _mm512_setzero_ps();
      static_for<NV>([&](auto q) LAOF_INLINE { acc[m][q] = b; });
    });
  }
  const float* base[NV];
  static_for<NV>([&](auto q) LAOF_INLINE { base[q] = src + s[q].ioff; });
  for (int t = 0; t < T; ++t) {
    const long o = toff[t];
    if constexpr (MR < NV) {
      // Few channels, many vectors: hold the MR broadcasts, stream the source vectors.
      __m512 wb[MR];
      static_for<MR>([&](auto m) LAOF_INLINE { wb[m] = _mm512_set1_ps(wp[m]); });
      static_for<NV>([&](auto q) LAOF_INLINE {
        __m512 v = _mm512_loadu_ps(base[q] + o);
        keep_in_register(v);
        static_for<MR>([&](auto m)
                           LAOF_INLINE { acc[m][q] = _mm512_fmadd_ps(wb[m], v, acc[m][q]); });
      });
    } else {
      __m512 xv[NV];
      static_for<NV>([&](auto q) LAOF_INLINE {
        __m512 v = _mm512_loadu_ps(base[q] + o);
        keep_in_register(v);
        xv[q] = v;
      });
      static_for<MR>([&](auto m) LAOF_INLINE {
        const __m512 wb = _mm512_set1_ps(wp[m]);
        static_for<NV>([&](auto q)
                           LAOF_INLINE { acc[m][q] = _mm512_fmadd_ps(wb, xv[q], acc[m][q]); });
      });
    }
    wp += MR;
  }
  static_for<MR>([&](auto m) LAOF_INLINE {
    static_for<NV>([&](auto q) LAOF_INLINE {
      _mm512_mask_storeu_ps(out + m * ocs + s[q].ooff, s[q].mask, acc[m][q]);
    });
  });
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
    // Pad the last tile with copies of a real slot whose stores are masked off.
    Slot tail[NV];
    for (int q = 0; q < NV; ++q) {
      tail[q] = s0 + q < ns ? slots[s0 + q] : Slot{slots[s0].ioff, slots[s0].ooff, 0};
    }
    fwd_tile<MR, NV>(T, toff, wp, src, tail, out, ocs, bias, accumulate);
  }
}

using FwdBlockFn = void (*)(int, const long*, const float*, const float*, const Slot*, int, float*,
                            long, const float*, bool);
constexpr FwdBlockFn kFwdBlock[13] = {nullptr,      fwd_block<1>, fwd_block<2>,  fwd_block<3>,
                                      fwd_block<4>, fwd_block<5>, fwd_block<6>,  fwd_block<7>,
                                      fwd_block<8>, fwd_block<9>, fwd_block<10>, fwd_block<11>,
                                      fwd_block<12>};

struct Block {
  int o0, mr;
};

// Cuts `cout` output channels into register-tile blocks. Cost model, per slot and tap: FMA
// issue (MR*NV/2 per cycle) or loads ((MR+NV+1)/2 per cycle), whichever binds, scaled by the
// wasted slots of the last tile, plus a per-block term for re-streaming the source.
void make_blocks(int cout, int ns, std::vector<Block>& blocks) {
  auto cost1 = [ns](int mr) {
    const int nv = kNV[mr];
    const double tiles = static_cast<double>((ns + nv - 1) / nv);
    return tiles * (std::max(mr * nv, mr + nv + 1) + 0.75 * nv) / ns;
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

// Packed weights and tap table of one forward-engine problem.
struct FwdPlan {
  int T = 0;
  std::vector<long> toff;
  std::vector<Block> blocks;
  ScratchBuf wpack;
};

// wval(m, t): weight of output channel m for tap t.
template <class WVal>
void pack_weights(FwdPlan& fp, int cout, int ns, WVal wval) {
  make_blocks(cout, ns, fp.blocks);
  float* wp = fp.wpack.get(static_cast<std::size_t>(fp.T) * cout);
  for (const Block& b : fp.blocks) {
    float* dst = wp + static_cast<long>(b.o0) * fp.T;
    for (int t = 0; t < fp.T; ++t) {
      for (int m = 0; m < b.mr; ++m) dst[t * b.mr + m] = wval(b.o0 + m, t);
    }
  }
}

void run_fwd(FwdPlan& fp, const float* src, const Slot* slots, int ns, float* out, long ocs,
             const float* bias, bool accumulate) {
  const float* wp = fp.wpack.data();
  for (const Block& b : fp.blocks) {
    kFwdBlock[b.mr](fp.T, fp.toff.data(), wp + static_cast<long>(b.o0) * fp.T, src, slots, ns,
                    out + b.o0 * ocs, ocs, bias != nullptr ? bias + b.o0 : nullptr, accumulate);
  }
}

// =============================================================================================
// Weight-gradient engine.

// Lane layout: Cg output channels per vector, Q = 16/Cg consecutive pixels per group.
struct DwPlan {
  int Cg = 16, Q = 1, OV = 1;
};

DwPlan plan_dw(int c_out, int OW) {
  DwPlan best;
  double best_score = -1.0;
  for (int cg : {16, 8, 4}) {
    const int q = kLanes / cg;
    if (q > OW) continue;
    const int ov = (c_out + cg - 1) / cg;
    // Fraction of useful lanes; folding pixels costs a shuffle per broadcast.
    const double score = static_cast<double>(c_out) / (ov * cg) - (q > 1 ? 0.04 : 0.0);
    if (score > best_score) {
      best_score = score;
      best = DwPlan{cg, q, ov};
    }
  }
  return best;
}

// 16x16 in-register transpose (r[i][l] <- r[l][i]) as four block-swap stages.
#define LAOF_TL(l, d) ((((l) & (d)) == 0) ? (l) : 16 + (l) - (d))
#define LAOF_TH(l, d) ((((l) & (d)) == 0) ? (l) + (d) : 16 + (l))
#define LAOF_IDX16(M, d)                                                                    \
  M(0, d), M(1, d), M(2, d), M(3, d), M(4, d), M(5, d), M(6, d), M(7, d), M(8, d), M(9, d), \
      M(10, d), M(11, d), M(12, d), M(13, d), M(14, d), M(15, d)
template <int d>
inline void transpose_stage(__m512* r) {
  for (int i = 0; i < 16; ++i) {
    if (i & d) continue;
    const __m512 a = r[i], b = r[i + d];
    r[i] = __builtin_shufflevector(a, b, LAOF_IDX16(LAOF_TL, d));
    r[i + d] = __builtin_shufflevector(a, b, LAOF_IDX16(LAOF_TH, d));
  }
}
#undef LAOF_TL
#undef LAOF_TH
#undef LAOF_IDX16
inline void transpose16(__m512* r) {
  transpose_stage<8>(r);
  transpose_stage<4>(r);
  transpose_stage<2>(r);
  transpose_stage<1>(r);
}

// Packs one row of OW pixels of dy (channel stride dycs) into the group-major panel:
// dst[gi*lda + v*16 + q*Cg + oc] = dy[v*Cg + oc, gi*Q + q] (zero outside c_out and OW).
void pack_dy_row(const float* dy, long dycs, int c_out, int OW, const DwPlan& pl, int GR,
                 float* dst, long lda) {
  const int Q = pl.Q, OV = pl.OV;
  const int nblk = (c_out + kLanes - 1) / kLanes;
  __m512 r[16];
  for (int b = 0; b < nblk; ++b) {
    for (int j0 = 0; j0 < OW; j0 += kLanes) {
      const int valid = std::min(kLanes, OW - j0);
      const __mmask16 m = lane_mask(valid);
      for (int i = 0; i < 16; ++i) {
        const int o = b * kLanes + i;
        r[i] = o < c_out ? _mm512_maskz_loadu_ps(m, dy + o * dycs + j0) : _mm512_setzero_ps();
      }
      transpose16(r);  // r[p] = the 16 channels of pixel j0 + p
      if (Q == 1) {
        for (int q = 0; q < valid; ++q) _mm512_store_ps(dst + (j0 + q) * lda + b * kLanes, r[q]);
      } else if (Q == 2) {
        for (int g2 = 0; g2 < 8 && j0 / 2 + g2 < GR; ++g2) {
          float* d = dst + (j0 / 2 + g2) * lda;
          const __m512 lo = __builtin_shufflevector(r[2 * g2], r[2 * g2 + 1], 0, 1, 2, 3, 4, 5, 6,
                                                    7, 16, 17, 18, 19, 20, 21, 22, 23);
          const __m512 hi = __builtin_shufflevector(r[2 * g2], r[2 * g2 + 1], 8, 9, 10, 11, 12, 13,
                                                    14, 15, 24, 25, 26, 27, 28, 29, 30, 31);
          if (2 * b < OV) _mm512_store_ps(d + (2 * b) * kLanes, lo);
          if (2 * b + 1 < OV) _mm512_store_ps(d + (2 * b + 1) * kLanes, hi);
        }
      } else {
        for (int g4 = 0; g4 < 4 && j0 / 4 + g4 < GR; ++g4) {
          float* d = dst + (j0 / 4 + g4) * lda;
          const __m512* t = r + 4 * g4;
          // Vector h = [t0.quarter_h, t1.quarter_h, t2.quarter_h, t3.quarter_h].
          const __m512 a01l = __builtin_shufflevector(t[0], t[1], 0, 1, 2, 3, 16, 17, 18, 19, 4, 5,
                                                      6, 7, 20, 21, 22, 23);
          const __m512 a01h = __builtin_shufflevector(t[0], t[1], 8, 9, 10, 11, 24, 25, 26, 27, 12,
                                                      13, 14, 15, 28, 29, 30, 31);
          const __m512 a23l = __builtin_shufflevector(t[2], t[3], 0, 1, 2, 3, 16, 17, 18, 19, 4, 5,
                                                      6, 7, 20, 21, 22, 23);
          const __m512 a23h = __builtin_shufflevector(t[2], t[3], 8, 9, 10, 11, 24, 25, 26, 27, 12,
                                                      13, 14, 15, 28, 29, 30, 31);
          const __m512 vs[4] = {__builtin_shufflevector(a01l, a23l, 0, 1, 2, 3, 4, 5, 6, 7, 16, 17,
                                                        18, 19, 20, 21, 22, 23),
                                __builtin_shufflevector(a01l, a23l, 8, 9, 10, 11, 12, 13, 14, 15,
                                                        24, 25, 26, 27, 28, 29, 30, 31),
                                __builtin_shufflevector(a01h, a23h, 0, 1, 2, 3, 4, 5, 6, 7, 16, 17,
                                                        18, 19, 20, 21, 22, 23),
                                __builtin_shufflevector(a01h, a23h, 8, 9, 10, 11, 12, 13, 14, 15,
                                                        24, 25, 26, 27, 28, 29, 30, 31)};
          for (int h = 0; h < 4 && 4 * b + h < OV; ++h) {
            _mm512_store_ps(d + (4 * b + h) * kLanes, vs[h]);
          }
        }
      }
    }
  }
}

// B operand: lane q*Cg + oc = p[q] (GCC 12's unmasked broadcast/permute intrinsics trip
// -Wuninitialized in their headers; the zero-masked forms with a full mask are equivalent).
template <int Q>
inline __m512 load_b(const float* p, __m512i ctrl) {
  if constexpr (Q == 1) {
    (void)ctrl;
    return _mm512_set1_ps(*p);
  } else {
    const __m512 v = _mm512_maskz_broadcast_f32x4(0xFFFF, _mm_loadu_ps(p));
    return _mm512_maskz_permutevar_ps(0xFFFF, v, ctrl);
  }
}

constexpr int kTR[5] = {0, 12, 10, 8, 6};  // taps per register tile for OVB vectors
constexpr int kTRmax = 12;

// C[t][v*16 ..] += sum over `rows` rows of GR groups: B_t * A for TR taps and OVB vectors.
template <int OVB, int Q>
void dw_tile(const float* const* xr0, long src_rs, int rows, int GR, const float* A, long lda,
             float* C, long ldc, __m512i ctrl) {
  constexpr int TR = kTR[OVB];
  __m512 acc[TR][OVB];
  static_for<TR>([&](auto t) LAOF_INLINE {
    static_for<OVB>([&](auto v)
                        LAOF_INLINE { acc[t][v] = _mm512_load_ps(C + t * ldc + v * kLanes); });
  });
  for (int r = 0; r < rows; ++r) {
    const float* xr[TR];
    static_for<TR>([&](auto t) LAOF_INLINE { xr[t] = xr0[t] + r * src_rs; });
    const float* a = A + static_cast<long>(r) * GR * lda;
    for (int gi = 0; gi < GR; ++gi) {
      __m512 av[OVB];
      static_for<OVB>([&](auto v) LAOF_INLINE { av[v] = _mm512_load_ps(a + v * kLanes); });
      static_for<TR>([&](auto t) LAOF_INLINE {
        const __m512 b = load_b<Q>(xr[t] + gi * Q, ctrl);
        static_for<OVB>([&](auto v)
                            LAOF_INLINE { acc[t][v] = _mm512_fmadd_ps(b, av[v], acc[t][v]); });
      });
      a += lda;
    }
  }
  static_for<TR>([&](auto t) LAOF_INLINE {
    static_for<OVB>([&](auto v)
                        LAOF_INLINE { _mm512_store_ps(C + t * ldc + v * kLanes, acc[t][v]); });
  });
}

using DwTileFn = void (*)(const float* const*, long, int, int, const float*, long, float*, long,
                          __m512i);
template <int OVB>
DwTileFn dw_fn_q(int q) {
  return q == 1 ? dw_tile<OVB, 1> : q == 2 ? dw_tile<OVB, 2> : dw_tile<OVB, 4>;
}
DwTileFn dw_fn(int ovb, int q) {
  switch (ovb) {
    case 1:
      return dw_fn_q<1>(q);
    case 2:
      return dw_fn_q<2>(q);
    case 3:
      return dw_fn_q<3>(q);
    default:
      return dw_fn_q<4>(q);
  }
}

// Accumulates dw over many calls of add(): each call contributes the pixels of `nrows` rows of
// OW pixels, row r of tap t at src[toff[t] + r*src_rs + pixel] and of dy at
// dy[o*dycs + r*dy_rs + pixel]. finish() adds the result into dw[o*dw_os + t].
class DwAccumulator {
 public:
  DwAccumulator(int T, int c_out, int OW) : T_(T), c_out_(c_out), OW_(OW) {
    pl_ = plan_dw(c_out, OW);
    GR_ = (OW + pl_.Q - 1) / pl_.Q;
    lda_ = static_cast<long>(pl_.OV) * kLanes;
    nvb_ = (pl_.OV + 3) / 4;  // vector blocks of at most 4 vectors, as even as possible
    // Rows per chunk: the packed dy chunk is about L1-sized (re-read by every tap block), but
    // at least 128 pixels so that streaming the accumulators C per chunk stays cheap when
    // c_out*T is large.
    const long row_bytes = GR_ * lda_ * static_cast<long>(sizeof(float));
    rc_ = static_cast<int>(std::max<long>({1, (32L << 10) / row_bytes, (128 + OW - 1) / OW}));
    Tpad_ = T + kTRmax;
    A_ = s().A.get(static_cast<std::size_t>(rc_ * GR_ * lda_));
    C_ = s().C.zeroed(static_cast<std::size_t>(Tpad_ * lda_));
    alignas(64) int ctrl_i[16];
    for (int l = 0; l < kLanes; ++l) ctrl_i[l] = (l / pl_.Cg) % 4;
    ctrl_ = _mm512_load_si512(ctrl_i);
  }

  // toff must have at least T entries; taps >= T (tile padding) reuse toff[0].
  void add(const float* src, const long* toff, long src_rs, const float* dy, long dycs, long dy_rs,
           int nrows) {
    for (int r0 = 0; r0 < nrows; r0 += rc_) {
      const int rows = std::min(rc_, nrows - r0);
      for (int rr = 0; rr < rows; ++rr) {
        pack_dy_row(dy + (r0 + rr) * dy_rs, dycs, c_out_, OW_, pl_, GR_,
                    A_ + static_cast<long>(rr) * GR_ * lda_, lda_);
      }
      const float* srow = src + r0 * src_rs;
      for (int b = 0, voff = 0; b < nvb_; ++b) {
        const int vsize = pl_.OV / nvb_ + (b < pl_.OV % nvb_ ? 1 : 0);
        const int TR = kTR[vsize];
        const DwTileFn fn = dw_fn(vsize, pl_.Q);
        const float* Ab = A_ + voff * kLanes;
        for (int t0 = 0; t0 < T_; t0 += TR) {
          const float* xr0[kTRmax];
          for (int t = 0; t < TR; ++t) xr0[t] = srow + (t0 + t < T_ ? toff[t0 + t] : toff[0]);
          fn(xr0, src_rs, rows, GR_, Ab, lda_, C_ + t0 * lda_ + voff * kLanes, lda_, ctrl_);
        }
        voff += vsize;
      }
    }
  }

  // dw[o*dw_os + t*dw_ts] += sum_q C[t][v*16 + q*Cg + oc]: a transpose, done in blocks of 16
  // taps so that C rows and dw rows are read/written in cache-friendly runs.
  void finish(float* dw, long dw_os, long dw_ts = 1) const {
    for (int t0 = 0; t0 < T_; t0 += kLanes) {
      const int t1 = std::min(T_, t0 + kLanes);
      for (int o = 0; o < c_out_; ++o) {
        const int v = o / pl_.Cg, oc = o % pl_.Cg;
        float* d = dw + o * dw_os;
        for (int t = t0; t < t1; ++t) {
          const float* c = C_ + t * lda_ + v * kLanes + oc;
          float sum = 0.0f;
          for (int q = 0; q < pl_.Q; ++q) sum += c[q * pl_.Cg];
          d[t * dw_ts] += sum;
        }
      }
    }
  }

 private:
  struct Scratch {
    ScratchBuf A, C;
  };
  static Scratch& s() {
    thread_local Scratch sc;
    return sc;
  }
  int T_, c_out_, OW_;
  DwPlan pl_;
  int GR_ = 0, nvb_ = 0, rc_ = 1;
  long lda_ = 0, Tpad_ = 0;
  float* A_ = nullptr;
  float* C_ = nullptr;
  __m512i ctrl_;
};

// =============================================================================================
// Weight gradient with pixels in the lanes, for small c_out (few output channels means few
// useful lanes in the GEMM form above). Accumulators live in a per-call "wide" buffer
// Wd[o][t][16] (16 partial sums per weight, L1/L2-resident for small c_out*T) and are reduced
// horizontally once at the end, so the image can be cut into L1-sized row chunks.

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

template <int MO, int KT>
void dwp_tile(const long* to, const float* src, const float* dy, long dycs, const Slot* slots,
              int ns, float* wd, long wd_os) {
  __m512 acc[MO][KT];
  static_for<MO>([&](auto m) LAOF_INLINE {
    static_for<KT>([&](auto t)
                       LAOF_INLINE { acc[m][t] = _mm512_load_ps(wd + m * wd_os + t * kLanes); });
  });
  const float* xo[KT];
  static_for<KT>([&](auto t) LAOF_INLINE { xo[t] = src + to[t]; });
  for (int i = 0; i < ns; ++i) {
    const long io = slots[i].ioff, oo = slots[i].ooff;
    const __mmask16 mk = slots[i].mask;
    __m512 d[MO];
    static_for<MO>([&](auto m)
                       LAOF_INLINE { d[m] = _mm512_maskz_loadu_ps(mk, dy + oo + m * dycs); });
    static_for<KT>([&](auto t) LAOF_INLINE {
      __m512 xv = _mm512_loadu_ps(xo[t] + io);
      keep_in_register(xv);
      static_for<MO>([&](auto m) LAOF_INLINE { acc[m][t] = _mm512_fmadd_ps(d[m], xv, acc[m][t]); });
    });
  }
  static_for<MO>([&](auto m) LAOF_INLINE {
    static_for<KT>([&](auto t)
                       LAOF_INLINE { _mm512_store_ps(wd + m * wd_os + t * kLanes, acc[m][t]); });
  });
}

constexpr int kPixKT[5] = {0, 12, 10, 8, 6};  // taps per tile for MO output channels

template <int MO>
void dwp_block(int T, const long* toff, const float* src, const float* dy, long dycs,
               const Slot* slots, int ns, float* wd, long wd_os) {
  constexpr int KT = kPixKT[MO];
  for (int t0 = 0; t0 < T; t0 += KT) {
    long to[KT];
    for (int t = 0; t < KT; ++t) to[t] = toff[t0 + t < T ? t0 + t : 0];
    dwp_tile<MO, KT>(to, src, dy, dycs, slots, ns, wd + t0 * kLanes, wd_os);
  }
}

using DwpBlockFn = void (*)(int, const long*, const float*, const float*, long, const Slot*, int,
                            float*, long);
constexpr DwpBlockFn kDwpBlock[5] = {nullptr, dwp_block<1>, dwp_block<2>, dwp_block<3>,
                                     dwp_block<4>};

// =============================================================================================
// Direct driver (stride 1).

struct DirectScratch {
  FwdPlan fwd;
  ScratchBuf src, wide;
  std::vector<Slot> slots;
  std::vector<long> toff;
};
thread_local DirectScratch t_direct;

bool direct_ok(const Conv2dGeom& g) {
  if (g.stride != 1 || g.pad > g.k - 1) return false;
  if (g.k == 1 && g.pad == 0) return static_cast<long>(g.h) * g.w >= 64;
  return g.out_w() >= 16 && g.w >= 16;
}

// out[img] (+)= correlation of the padded src[img] for every image.
template <class WVal>
void direct_correlate(const PadPlan& p, int n, const float* src, long src_is, int cout, WVal wval,
                      float* out, long out_is, const float* bias, bool accumulate) {
  DirectScratch& s = t_direct;
  s.fwd.T = p.C * p.k * p.k;
  pad_taps(p, s.fwd.toff);
  pad_slots(p, s.slots);
  const int ns = static_cast<int>(s.slots.size());
  pack_weights(s.fwd, cout, ns, wval);
  const long ocs = static_cast<long>(p.OH) * p.OW;
  float* padded = p.direct_src ? nullptr : s.src.get(static_cast<std::size_t>(padded_floats(p)));
  for (int i = 0; i < n; ++i) {
    const float* in = src + i * src_is;
    if (!p.direct_src) {
      pad_copy(p, in, padded);
      in = padded;
    }
    run_fwd(s.fwd, in, s.slots.data(), ns, out + i * out_is, ocs, bias, accumulate);
  }
}

void direct_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                    bool accumulate) {
  const PadPlan p = make_pad_plan(g.c_in, g.h, g.w, g.k, g.pad);
  const long xs = static_cast<long>(g.c_in) * g.h * g.w;
  const long ys = static_cast<long>(g.c_out) * g.out_h() * g.out_w();
  auto wval = [&](int o, int t) { return w.w[o * w.os + t]; };
  direct_correlate(p, g.n, x, xs, g.c_out, wval, y, ys, b, accumulate);
}

// dx = full correlation of dy (padded by k-1-pad) with the flipped, transposed kernel.
void direct_backward_data(const Conv2dGeom& g, WeightView w, const float* dy, float* dx) {
  const int k = g.k, kk = k * k;
  const PadPlan p = make_pad_plan(g.c_out, g.out_h(), g.out_w(), k, k - 1 - g.pad);
  const long dys = static_cast<long>(g.c_out) * g.out_h() * g.out_w();
  const long dxs = static_cast<long>(g.c_in) * g.h * g.w;
  // Tap t = (o*k + u)*k + v reads w[o, c, k-1-u, k-1-v].
  auto wval = [&](int c, int t) {
    const int o = t / kk, uv = t % kk;
    return w.w[o * w.os + c * kk + (kk - 1 - uv)];
  };
  direct_correlate(p, g.n, dy, dys, g.c_in, wval, dx, dxs, nullptr, true);
}

// Output rows per chunk of the pixel-lane weight gradient: the chunk's source rows (all input
// channels, k-1 halo rows included) stay in L1 across all tiles.
int pixel_chunk_rows(const Conv2dGeom& g, const PadPlan& p) {
  const long chunk_bytes = 24L << 10;
  const long row_bytes = static_cast<long>(g.c_in) * p.Wp * static_cast<long>(sizeof(float));
  return static_cast<int>(
      std::clamp<long>(chunk_bytes / std::max<long>(1, row_bytes) - (p.k - 1), 1, p.OH));
}

// Pixel lanes win when few output channels would leave GEMM-form lanes idle, or when a chunk
// holds enough slots to amortise loading/storing the accumulator tiles (few input channels).
bool use_pixel_lanes_dw(const Conv2dGeom& g, const PadPlan& p) {
  const long slots_per_chunk =
      static_cast<long>(pixel_chunk_rows(g, p)) * ((p.OW + kLanes - 1) / kLanes);
  return g.c_out <= 8 || slots_per_chunk >= 32;
}

void direct_backward_weight_pixel(const Conv2dGeom& g, const PadPlan& p, const float* x,
                                  const float* dy, float* dw, long dw_os) {
  DirectScratch& s = t_direct;
  const int T = g.c_in * g.k * g.k;
  const long xs = static_cast<long>(g.c_in) * g.h * g.w;
  const long P = static_cast<long>(p.OH) * p.OW;
  const long ys = g.c_out * P;
  pad_taps(p, s.toff);
  pad_slots(p, s.slots);
  const int spr = (p.OW + kLanes - 1) / kLanes;  // slots per output row
  const int rch = pixel_chunk_rows(g, p);
  const long wd_os = static_cast<long>(T + kPixKT[1]) * kLanes;
  float* wd = s.wide.zeroed(static_cast<std::size_t>(g.c_out * wd_os));
  float* padded = p.direct_src ? nullptr : s.src.get(static_cast<std::size_t>(padded_floats(p)));
  for (int i = 0; i < g.n; ++i) {
    const float* in = x + i * xs;
    if (!p.direct_src) {
      pad_copy(p, in, padded);
      in = padded;
    }
    const float* dyi = dy + i * ys;
    for (int r0 = 0; r0 < p.OH; r0 += rch) {
      const int rows = std::min(rch, p.OH - r0);
      const Slot* sl = s.slots.data() + static_cast<long>(r0) * spr;
      for (int o0 = 0; o0 < g.c_out; o0 += 4) {
        const int mo = std::min(4, g.c_out - o0);
        kDwpBlock[mo](T, s.toff.data(), in, dyi + o0 * P, P, sl, rows * spr, wd + o0 * wd_os,
                      wd_os);
      }
    }
  }
  for (int o = 0; o < g.c_out; ++o) {
    for (int t = 0; t < T; ++t) {
      dw[o * dw_os + t] += hsum(_mm512_load_ps(wd + o * wd_os + t * kLanes));
    }
  }
}

void direct_backward_weight(const Conv2dGeom& g, const float* x, const float* dy, float* dw,
                            long dw_os) {
  DirectScratch& s = t_direct;
  const PadPlan p = make_pad_plan(g.c_in, g.h, g.w, g.k, g.pad);
  if (use_pixel_lanes_dw(g, p)) {
    direct_backward_weight_pixel(g, p, x, dy, dw, dw_os);
    return;
  }
  const int T = g.c_in * g.k * g.k;
  const long xs = static_cast<long>(g.c_in) * g.h * g.w;
  const long P = static_cast<long>(p.OH) * p.OW;
  const long ys = g.c_out * P;
  pad_taps(p, s.toff);
  DwAccumulator acc(T, g.c_out, p.OW);
  float* padded = p.direct_src ? nullptr : s.src.get(static_cast<std::size_t>(padded_floats(p)));
  for (int i = 0; i < g.n; ++i) {
    const float* in = x + i * xs;
    if (!p.direct_src) {
      pad_copy(p, in, padded);
      in = padded;
    }
    acc.add(in, s.toff.data(), p.Wp, dy + i * ys, P, p.OW, p.OH);
  }
  acc.finish(dw, dw_os);
}

// =============================================================================================
// Packed driver (im2col over a batch of images).

struct PackedScratch {
  FwdPlan fwd;
  ScratchBuf col, tmp, dyb;
  std::vector<Slot> slots;
  std::vector<long> toff;
};
thread_local PackedScratch t_packed;

constexpr long kPanelCols = 64;  // panel widths are padded to a multiple of this

struct Batching {
  int nb;  // images per batch
  long P;  // output pixels per image
  long K;  // taps (c_in*k*k)
};

Batching packed_batching(const Conv2dGeom& g) {
  Batching b;
  b.P = static_cast<long>(g.out_h()) * g.out_w();
  b.K = static_cast<long>(g.c_in) * g.k * g.k;
  // About 512 KiB of im2col panel (L2-resident while every output-channel block streams it),
  // but at least 128 pixels per batch so that register tiles are full.
  const long by_size = (128L << 10) / std::max<long>(1, b.K * b.P);
  const long by_pixels = (128 + b.P - 1) / b.P;
  b.nb = static_cast<int>(std::clamp<long>(std::max(by_size, by_pixels), 1, g.n));
  return b;
}

// Slots of a flat panel of N pixels (N a multiple of 16), written to out[pixel].
void flat_slots(long N, std::vector<Slot>& slots) {
  slots.clear();
  for (long j = 0; j < N; j += kLanes) slots.push_back(Slot{j, j, lane_mask(N - j)});
}

// Slots that write image j's pixels straight into y (P a multiple of 16).
void image_slots(int cnt, long P, long ys, std::vector<Slot>& slots) {
  slots.clear();
  for (int j = 0; j < cnt; ++j) {
    for (long p = 0; p < P; p += kLanes) slots.push_back(Slot{j * P + p, j * ys + p, 0xFFFF});
  }
}

// Fills col [K, ld] with the im2col of images [i0, i0+cnt), zero beyond cnt*P.
void packed_im2col(const Conv2dGeom& g, const float* x, int i0, int cnt, long P, long K, long ld,
                   float* col) {
  const long xs = static_cast<long>(g.c_in) * g.h * g.w;
  for (int j = 0; j < cnt; ++j) im2col(x + (i0 + j) * xs, g, g.out_h(), g.out_w(), col + j * P, ld);
  const long N = cnt * P;
  if (N < ld) {
    for (long t = 0; t < K; ++t) std::fill(col + t * ld + N, col + (t + 1) * ld, 0.0f);
  }
}

void packed_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                    bool accumulate) {
  PackedScratch& s = t_packed;
  const Batching bt = packed_batching(g);
  const long P = bt.P, K = bt.K;
  const long ys = g.c_out * P;
  const long ldmax = round_up(bt.nb * P, kPanelCols);
  float* col = s.col.get(static_cast<std::size_t>(K * ldmax + kLanes));
  const bool direct_out = (P % kLanes == 0);
  float* tmp = direct_out ? nullptr : s.tmp.get(static_cast<std::size_t>(g.c_out * ldmax));
  s.fwd.T = static_cast<int>(K);
  int packed_for = -1;  // slot/tap tables are rebuilt when the batch size changes
  for (int i0 = 0; i0 < g.n; i0 += bt.nb) {
    const int cnt = std::min(bt.nb, g.n - i0);
    const long ld = round_up(cnt * P, kPanelCols);
    packed_im2col(g, x, i0, cnt, P, K, ld, col);
    if (packed_for != cnt) {
      s.fwd.toff.resize(static_cast<std::size_t>(K));
      for (long t = 0; t < K; ++t) s.fwd.toff[t] = t * ld;
      if (direct_out) {
        image_slots(cnt, P, ys, s.slots);
      } else {
        flat_slots(cnt * P, s.slots);
      }
      if (packed_for < 0) {
        pack_weights(s.fwd, g.c_out, static_cast<int>(s.slots.size()),
                     [&](int o, int t) { return w.w[o * w.os + t]; });
      }
      packed_for = cnt;
    }
    const int ns = static_cast<int>(s.slots.size());
    if (direct_out) {
      run_fwd(s.fwd, col, s.slots.data(), ns, y + i0 * ys, P, b, accumulate);
      continue;
    }
    run_fwd(s.fwd, col, s.slots.data(), ns, tmp, ld, nullptr, false);
    for (int j = 0; j < cnt; ++j) {
      for (int o = 0; o < g.c_out; ++o) {
        const float* src = tmp + o * ld + j * P;
        float* dst = y + (i0 + j) * ys + o * P;
        if (accumulate) {
          for (long q = 0; q < P; ++q) dst[q] += src[q];
        } else {
          const float bo = b != nullptr ? b[o] : 0.0f;
          for (long q = 0; q < P; ++q) dst[q] = src[q] + bo;
        }
      }
    }
  }
}

void packed_backward(const Conv2dGeom& g, const float* x, WeightView w, const float* dy, float* dx,
                     float* dw, long dw_os) {
  PackedScratch& s = t_packed;
  const Batching bt = packed_batching(g);
  const long P = bt.P, K = bt.K;
  const long xs = static_cast<long>(g.c_in) * g.h * g.w;
  const long ys = g.c_out * P;
  const long ldmax = round_up(bt.nb * P, kPanelCols);
  // (+ slack: the dw engine's 4-float B loads may read past the last panel row)
  float* col = s.col.get(static_cast<std::size_t>(K * ldmax + kLanes));
  std::fill(col + K * ldmax, col + K * ldmax + kLanes, 0.0f);
  float* dyb = s.dyb.get(static_cast<std::size_t>(g.c_out * ldmax));
  // dw: the panel is viewed as rows of kPanelCols pixels.
  std::optional<DwAccumulator> acc;
  if (dw != nullptr) {
    acc.emplace(static_cast<int>(K), g.c_out, static_cast<int>(kPanelCols));
    s.toff.resize(static_cast<std::size_t>(K));
  }
  int planned_for = -1;
  for (int i0 = 0; i0 < g.n; i0 += bt.nb) {
    const int cnt = std::min(bt.nb, g.n - i0);
    const long N = cnt * P;
    const long ld = round_up(N, kPanelCols);
    // dY of the batch as a zero-padded [c_out, ld] panel.
    for (int o = 0; o < g.c_out; ++o) {
      float* d = dyb + o * ld;
      for (int j = 0; j < cnt; ++j) {
        const float* src = dy + (i0 + j) * ys + o * P;
        std::copy(src, src + P, d + j * P);
      }
      std::fill(d + N, d + ld, 0.0f);
    }
    if (dw != nullptr) {
      packed_im2col(g, x, i0, cnt, P, K, ld, col);
      for (long t = 0; t < K; ++t) s.toff[t] = t * ld;
      acc->add(col, s.toff.data(), kPanelCols, dyb, ld, kPanelCols,
               static_cast<int>(ld / kPanelCols));
    }
    if (dx != nullptr) {
      // dcol [K, ld] = W^T dY: forward engine with taps = output channels.
      if (planned_for != cnt) {
        s.fwd.T = g.c_out;
        s.fwd.toff.resize(static_cast<std::size_t>(g.c_out));
        for (int o = 0; o < g.c_out; ++o) s.fwd.toff[o] = o * ld;
        flat_slots(ld, s.slots);
        if (planned_for < 0) {
          pack_weights(s.fwd, static_cast<int>(K), static_cast<int>(s.slots.size()),
                       [&](int m, int o) { return w.w[o * w.os + m]; });
        }
        planned_for = cnt;
      }
      run_fwd(s.fwd, dyb, s.slots.data(), static_cast<int>(s.slots.size()), col, ld, nullptr,
              false);
      for (int j = 0; j < cnt; ++j)
        col2im_add(col + j * P, ld, g, g.out_h(), g.out_w(), dx + (i0 + j) * xs);
    }
  }
  if (acc) acc->finish(dw, dw_os);
}

// =============================================================================================
// ConvTranspose2d(k=2, s=2): Y'[(o,a,b), p] = sum_c wt[c, (o,a,b)] x[c, p] over the pixels p of
// x, with y[o, 2i+a, 2j+b] = Y'[(o,a,b), i*w+j] + bias[o]. Needs h*w % 16 == 0 (vectors never
// straddle images); the caller uses Eigen otherwise.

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

namespace {}  // namespace

bool simd_available() {
  return true;
}

// Below 16 output pixels per image the packed panel wastes lanes and the weight-gradient
// reduction is too short for the register tiles; Eigen's GEMM is faster there.
bool use_eigen(const Conv2dGeom& g) {
  return static_cast<long>(g.out_h()) * g.out_w() < 16;
}

void simd_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                  bool accumulate) {
  if (direct_ok(g)) {
    direct_forward(g, x, w, b, y, accumulate);
  } else if (use_eigen(g)) {
    gemm_forward(g, x, w, b, y, accumulate);
  } else {
    packed_forward(g, x, w, b, y, accumulate);
  }
}

void simd_backward(const Conv2dGeom& g, const float* x, WeightView w, const float* dy, float* dx,
                   float* dw, long dw_os) {
  if (direct_ok(g)) {
    if (dx != nullptr) direct_backward_data(g, w, dy, dx);
    if (dw != nullptr) direct_backward_weight(g, x, dy, dw, dw_os);
  } else if (use_eigen(g)) {
    gemm_backward(g, x, w, dy, dx, dw, dw_os);
  } else {
    packed_backward(g, x, w, dy, dx, dw, dw_os);
  }
}

#else  // !__AVX512F__

bool simd_available() {
  return false;
}
bool simd_transpose_ok(int, int) {
  return false;
}
void simd_conv_transpose2x2_forward(int, int, int, int, int, const float*, const float*,
                                    const float*, float*) {}
void simd_conv_transpose2x2_backward(int, int, int, int, int, const float*, const float*,
                                     const float*, float*, float*) {}
void simd_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                  bool accumulate) {
  gemm_forward(g, x, w, b, y, accumulate);
}
void simd_backward(const Conv2dGeom& g, const float* x, WeightView w, const float* dy, float* dx,
                   float* dw, long dw_os) {
  gemm_backward(g, x, w, dy, dx, dw, dw_os);
}

#endif

}  // namespace laof::nn::kernels::detail
