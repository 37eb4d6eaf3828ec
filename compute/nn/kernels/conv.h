// Convolution kernels on raw NCHW float32 buffers (single-threaded, deterministic).
//
// Conventions shared by every function in this header:
//  * Tensors are dense, row-major NCHW: element x[n,c,i,j] is x[((n*C + c)*H + i)*W + j].
//  * Forward functions OVERWRITE their output. Backward functions ACCUMULATE (+=) into every
//    gradient buffer that is non-null and skip the null ones.
//  * Results are a pure function of the inputs and shapes: the same call gives bitwise the same
//    output on every run and thread (no threading inside, no global mutable state; the only
//    state is per-thread scratch memory that grows and is reused). Two threads may call any
//    kernel concurrently on different output buffers.
//  * Inputs must be finite for the results to match the reference elementwise: the vectorised
//    paths may multiply a non-finite input by an exact zero weight/gradient lane (0*inf = NaN)
//    where the reference would skip it.
//  * Accumulation order differs from a naive loop, so results agree with a double-precision
//    reference to float rounding (relative ~1e-6 of the magnitude of the summed terms), not
//    bitwise.
//
// Implementation (see conv_simd.cpp): on AVX-512 builds, register-tiled kernels without a GEMM
// library. Stride-1 convolutions whose output rows are >= 16 wide (and 1x1 convolutions) run
// directly on zero-padded copies of x / dy, with no im2col: dx is the "full" correlation of dy
// with the flipped kernel, dw a GEMM with output channels (or, for few input channels, pixels)
// in the vector lanes. Other geometries (small images, stride 2) use an im2col panel batched
// over images with the same kernels; fewer than 16 output pixels per image (2x2, 1x1) use
// Eigen's GEMM. Builds without AVX-512 use im2col + Eigen throughout. Scratch memory is
// thread_local and grows to the largest call; steady-state calls do not allocate.
#pragma once

#include <cstdint>

namespace laof::nn::kernels {

// Geometry of a 2-D convolution with a square k x k kernel, equal stride in both dimensions and
// symmetric zero padding.
//   input  x [n, c_in, h, w]
//   weight w [c_out, c_in, k, k]
//   bias   b [c_out]
//   output y [n, c_out, out_h, out_w],  out_h = (h + 2*pad - k)/stride + 1 (same for out_w).
// Requires n, c_in, c_out, h, w, k, stride >= 1, pad >= 0 and h + 2*pad >= k, w + 2*pad >= k.
struct Conv2dGeom {
  int n, c_in, h, w;
  int c_out, k, stride, pad;
  int out_h() const { return (h + 2 * pad - k) / stride + 1; }
  int out_w() const { return (w + 2 * pad - k) / stride + 1; }
};

// Forward convolution (cross-correlation, as in PyTorch's Conv2d):
//   y[n,o,i,j] = b[o] + sum_{c<c_in, u<k, v<k} w[o,c,u,v] * x[n,c, i*stride+u-pad, j*stride+v-pad]
// with x taken as 0 outside [0,h) x [0,w). b may be null (no bias). y is overwritten.
// FLOPs: 2 * n * c_out * out_h * out_w * c_in * k * k.
void conv2d_forward(const Conv2dGeom& g, const float* x, const float* w, const float* b, float* y);

// Backward of conv2d_forward given dy [n, c_out, out_h, out_w]; accumulates (+=):
//   dx[n,c,p,q] += sum of w[o,c,u,v] * dy[n,o,i,j]
//                  over all (o,i,j,u,v) with i*stride+u-pad = p and j*stride+v-pad = q
//   dw[o,c,u,v] += sum_{n,i,j} dy[n,o,i,j] * x[n,c, i*stride+u-pad, j*stride+v-pad]
//   db[o]       += sum_{n,i,j} dy[n,o,i,j]
// Shapes: dx like x [n,c_in,h,w], dw like w [c_out,c_in,k,k], db [c_out]. Any of dx, dw, db may be
// null and is then skipped; x is only read when dw is non-null, w only when dx is non-null.
// dx_uninitialised: dx holds no values yet; it is then written as if zero-filled first (bit for
// bit), without the zero-fill where the kernel can overwrite it.
void conv2d_backward(const Conv2dGeom& g, const float* x, const float* w, const float* dy,
                     float* dx, float* dw, float* db, bool dx_uninitialised = false);

// 2 * n * c_out * out_h * out_w * c_in * k * k for `c_in` of the input channels: one dense pass
// (the FLOP counts of flops.h).
uint64_t conv2d_pass_flops(const Conv2dGeom& g, int c_in);

// Transposed convolution with kernel 2, stride 2, no padding (PyTorch ConvTranspose2d weight
// layout wt [c_in, c_out, 2, 2]):
//   y[n,o,2i+a,2j+b] = bias[o] + sum_c x[n,c,i,j] * wt[c,o,a,b]     (a, b in {0,1})
//   x [n, c_in, h, w] -> y [n, c_out, 2h, 2w].  bias may be null. y is overwritten.
// FLOPs: 2 * n * c_in * c_out * 4 * h * w.
void conv_transpose2x2_forward(int n, int c_in, int h, int w, int c_out, const float* x,
                               const float* wt, const float* b, float* y);

// Backward of conv_transpose2x2_forward given dy [n, c_out, 2h, 2w]; accumulates (+=):
//   dx[n,c,i,j]  += sum_{o,a,b} wt[c,o,a,b] * dy[n,o,2i+a,2j+b]
//   dwt[c,o,a,b] += sum_{n,i,j} x[n,c,i,j] * dy[n,o,2i+a,2j+b]
//   db[o]        += sum_{n,p,q} dy[n,o,p,q]
// Null gradient pointers are skipped.
void conv_transpose2x2_backward(int n, int c_in, int h, int w, int c_out, const float* x,
                                const float* wt, const float* dy, float* dx, float* dw, float* db);

// Fused convolution of concat(x_img, broadcast(z)) along channels:
//   x_img [n, c_img, h, w]; z [n, c_z] with c_z = g.c_in - c_img; the virtual input is
//   X[n,c,i,j] = x_img[n,c,i,j] for c < c_img and X[n,c,i,j] = z[n, c-c_img] otherwise
//   (spatially constant channels), with zero padding outside the image as usual.
//   w is the ordinary weight [c_out, c_img + c_z, k, k] (image channels first).
// Result: exactly conv2d_forward(g, X, w, b, y) up to float rounding. The z part is computed as
//   T[o,u,v] = sum_c w[o,c_img+c,u,v] * z[n,c]               (per image, O(c_out*c_z*k*k))
//   y[n,o,i,j] += sum_{(u,v) valid at (i,j)} T[o,u,v]
// where tap (u,v) is valid at (i,j) when the input pixel (i*stride+u-pad, j*stride+v-pad) lies
// inside [0,h) x [0,w). Validity factorises into a row condition and a column condition, and
// consecutive rows (columns) with the same valid range form a class (k=3, pad=1, stride=1:
// first, interior, last), so per image the z part costs O(c_out*c_z*k*k) for T plus
// O(c_out*k*k) per row class x column class, plus writing y once: never O(h*w*c_z).
// Any k, stride, pad supported. c_img may be 0 (x_img may then be null).
void conv2d_broadcast_forward(const Conv2dGeom& g, int c_img, const float* x_img, const float* z,
                              const float* w, const float* b, float* y);

// Backward of conv2d_broadcast_forward; accumulates (+=), nulls skipped:
//   dx_img [n, c_img, h, w]  as conv2d_backward's dx restricted to the image channels
//   dz[n,c]          += sum_{o,u,v} w[o,c_img+c,u,v] * G[n,o,u,v]
//   dw[o,c_img+c,u,v] += sum_n z[n,c] * G[n,o,u,v]       (image-channel part of dw as conv2d)
//   db[o]            += sum_{n,i,j} dy[n,o,i,j]
// where G[n,o,u,v] = sum_{(i,j) : tap (u,v) valid at (i,j)} dy[n,o,i,j] (a rectangle sum of dy;
// one pass over dy per image), so the z part costs O(c_out*h*w + n*c_out*c_z*k*k) in all.
void conv2d_broadcast_backward(const Conv2dGeom& g, int c_img, const float* x_img, const float* z,
                               const float* w, const float* dy, float* dx_img, float* dz, float* dw,
                               float* db);

}  // namespace laof::nn::kernels
