// The two AVX-512 convolution drivers that simd_forward / simd_backward (conv_simd.cpp) choose
// between; both run the engines of conv_simd_forward.h and conv_simd_weight_grad.h.
//  * direct (conv_simd_direct.cpp): stride 1, pad <= k-1, output rows >= 16 wide, or 1x1 without
//    padding (direct_ok). The engines read zero-padded copies of x / dy directly (tap offsets
//    c*plane + u*Wp + v); no im2col.
//  * packed (conv_simd_packed.cpp): everything else. im2col of a batch of images into a flat
//    [K, N] panel (N = images*pixels, zero-padded to a multiple of 64), then the same engines
//    with toff[t] = t*ld; dx = col2im(W^T dY).
// Arguments as simd_forward / simd_backward (conv_detail.h); dx / dw accumulate (+=).
// (ConvTranspose2x2's driver, conv_simd_transpose.cpp, is declared in conv_detail.h.)
// Internal; AVX-512 only.
#pragma once

#if defined(__AVX512F__)
#include "nn/kernels/conv_detail.h"

namespace laof::nn::kernels::detail::simd {

bool direct_ok(const Conv2dGeom& g);
void direct_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                    bool accumulate);
// dx += the data gradient; accumulate false: dx = 0 + the data gradient (dx need not hold
// values: each element is written once, from a +0 accumulator, as accumulating into zeros).
void direct_backward_data(const Conv2dGeom& g, WeightView w, const float* dy, float* dx,
                          bool accumulate = true);
// dw[o*dw_os + t] += the weight gradient.
void direct_backward_weight(const Conv2dGeom& g, const float* x, const float* dy, float* dw,
                            long dw_os);

void packed_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                    bool accumulate);
// dx and dw may each be null (not computed).
void packed_backward(const Conv2dGeom& g, const float* x, WeightView w, const float* dy, float* dx,
                     float* dw, long dw_os);

}  // namespace laof::nn::kernels::detail::simd

#endif  // __AVX512F__
