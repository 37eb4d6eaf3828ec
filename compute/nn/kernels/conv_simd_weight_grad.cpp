// Weight-gradient engine of the AVX-512 convolution kernels: the GEMM-form register tiles
// (dw_tile) with the dy packing they read (pack_dy_row) and DwAccumulator, and the pixel-lane
// tiles (dwp_tile). See conv_simd_weight_grad.h.
#include "nn/kernels/conv_simd_weight_grad.h"

#if defined(__AVX512F__)
#include <algorithm>
#include <cstddef>

#include "nn/kernels/conv_detail.h"

namespace laof::nn::kernels::detail::simd {
namespace {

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

// ---------------------------------------------------------------------------------------------
// Pixel-lane form (few output channels means few useful lanes in the GEMM form above). The
// accumulators live in a per-call "wide" buffer wd[o][t][16] (16 partial sums per weight,
// L1/L2-resident for small c_out*T) and are reduced horizontally once at the end, so the
// caller can cut the image into L1-sized row chunks.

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

}  // namespace

// ---------------------------------------------------------------------------------------------
// DwAccumulator.

struct DwAccumulator::Scratch {
  ScratchBuf A, C;
};

DwAccumulator::Scratch& DwAccumulator::s() {
  thread_local Scratch sc;
  return sc;
}

DwAccumulator::DwAccumulator(int T, int c_out, int OW) : T_(T), c_out_(c_out), OW_(OW) {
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

void DwAccumulator::add(const float* src, const long* toff, long src_rs, const float* dy, long dycs,
                        long dy_rs, int nrows) {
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

void DwAccumulator::finish(float* dw, long dw_os, long dw_ts) const {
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

void dw_pixel_block(int mo, int T, const long* toff, const float* src, const float* dy, long dycs,
                    const Slot* slots, int ns, float* wd, long wd_os) {
  kDwpBlock[mo](T, toff, src, dy, dycs, slots, ns, wd, wd_os);
}

}  // namespace laof::nn::kernels::detail::simd

#endif  // __AVX512F__
