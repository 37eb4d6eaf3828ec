// Forward engine of the AVX-512 convolution kernels ("correlation over a tap table"):
//   out[m, pixel] (+)= sum_t W[t, m] * src[toff[t] + ioff(pixel)]
// A register tile holds MR output channels x NV slots (vectors of 16 output pixels); the inner
// loop over taps t loads NV source vectors and broadcasts MR weights (MR*NV FMAs). The drivers
// (conv_simd_direct.cpp, conv_simd_packed.cpp, conv_simd_transpose.cpp) use it for the forward
// pass, the data gradient and the GEMMs against an im2col panel: they fill a FwdPlan's tap table
// (toff, T taps), pack the weights with pack_weights and call run_fwd once per source.
// Internal; AVX-512 only. The register tiles themselves are in conv_simd_forward.cpp.
#pragma once

#if defined(__AVX512F__)
#include <vector>

#include "nn/kernels/conv_detail.h"
#include "nn/kernels/conv_simd_common.h"

namespace laof::nn::kernels::detail::simd {

struct Block {
  int o0, mr;
};

// Cuts `cout` output channels into register-tile blocks. Cost model, per slot and tap: FMA
// issue (MR*NV/2 per cycle) or loads ((MR+NV+1)/2 per cycle), whichever binds, scaled by the
// wasted slots of the last tile, plus a per-block term for re-streaming the source.
void make_blocks(int cout, int ns, std::vector<Block>& blocks);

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

// out[m*ocs + slot pixel] (+)= the correlation of src over fp's taps for every output channel
// m of fp's blocks and each of the ns slots. With accumulate the result is added to out (bias
// ignored), otherwise out = result + bias[m] (bias may be null).
void run_fwd(FwdPlan& fp, const float* src, const Slot* slots, int ns, float* out, long ocs,
             const float* bias, bool accumulate);

}  // namespace laof::nn::kernels::detail::simd

#endif  // __AVX512F__
