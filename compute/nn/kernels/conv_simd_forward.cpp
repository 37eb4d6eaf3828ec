// Forward engine of the AVX-512 convolution kernels: the register tiles (fwd_tile), their
// blocking over output channels (make_blocks) and run_fwd. See conv_simd_forward.h.
#include "nn/kernels/conv_simd_forward.h"

#if defined(__AVX512F__)
#include <algorithm>

namespace laof::nn::kernels::detail::simd {
namespace {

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

}  // namespace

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

void run_fwd(FwdPlan& fp, const float* src, const Slot* slots, int ns, float* out, long ocs,
             const float* bias, bool accumulate) {
  const float* wp = fp.wpack.data();
  for (const Block& b : fp.blocks) {
    kFwdBlock[b.mr](fp.T, fp.toff.data(), wp + static_cast<long>(b.o0) * fp.T, src, slots, ns,
                    out + b.o0 * ocs, ocs, bias != nullptr ? bias + b.o0 : nullptr, accumulate);
  }
}

}  // namespace laof::nn::kernels::detail::simd

#endif  // __AVX512F__
