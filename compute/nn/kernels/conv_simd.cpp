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
// Files (all internal to kernels/; AVX-512 only except this one):
//   conv_simd_common.h             lanes, masks, static_for, Slot
//   conv_simd_forward.{h,cpp}      the forward engine (FwdPlan, pack_weights, run_fwd)
//   conv_simd_weight_grad.{h,cpp}  the weight-gradient engine (DwAccumulator; pixel-lane form)
//   conv_simd_drivers.h            the direct and packed drivers' entry points
//   conv_simd_direct.cpp           the direct driver
//   conv_simd_packed.cpp           the packed driver
//   conv_simd_transpose.cpp        ConvTranspose2x2 on the same engines
//   conv_simd.cpp                  this overview, the choice of driver (simd_forward /
//                                  simd_backward) and the fallbacks without AVX-512
//
// Determinism: loop orders and blockings depend only on the geometry; no threads, no atomics.
#include "nn/kernels/conv_detail.h"
#include "nn/kernels/conv_simd_drivers.h"

namespace laof::nn::kernels::detail {

#if defined(__AVX512F__)

namespace {

// Below 16 output pixels per image the packed panel wastes lanes and the weight-gradient
// reduction is too short for the register tiles; Eigen's GEMM is faster there.
bool use_eigen(const Conv2dGeom& g) {
  return static_cast<long>(g.out_h()) * g.out_w() < 16;
}

}  // namespace

bool simd_available() {
  return true;
}

void simd_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                  bool accumulate) {
  if (simd::direct_ok(g)) {
    simd::direct_forward(g, x, w, b, y, accumulate);
  } else if (use_eigen(g)) {
    gemm_forward(g, x, w, b, y, accumulate);
  } else {
    simd::packed_forward(g, x, w, b, y, accumulate);
  }
}

bool simd_backward_data_overwrite(const Conv2dGeom& g, WeightView w, const float* dy, float* dx) {
  if (!simd::direct_ok(g)) return false;
  simd::direct_backward_data(g, w, dy, dx, false);
  return true;
}

void simd_backward(const Conv2dGeom& g, const float* x, WeightView w, const float* dy, float* dx,
                   float* dw, long dw_os) {
  if (simd::direct_ok(g)) {
    if (dx != nullptr) simd::direct_backward_data(g, w, dy, dx);
    if (dw != nullptr) simd::direct_backward_weight(g, x, dy, dw, dw_os);
  } else if (use_eigen(g)) {
    gemm_backward(g, x, w, dy, dx, dw, dw_os);
  } else {
    simd::packed_backward(g, x, w, dy, dx, dw, dw_os);
  }
}

#else  // !__AVX512F__

bool simd_available() {
  return false;
}
bool simd_transpose_ok(int, int) {
  return false;
}
bool simd_backward_data_overwrite(const Conv2dGeom&, WeightView, const float*, float*) {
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
