// Internal helpers shared by the convolution kernels (conv*.cpp). Not part of the public API.
#pragma once

#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <new>

#include "nn/kernels/conv.h"

namespace laof::nn::kernels::detail {

// 64-byte aligned float buffer that only grows; used as per-thread scratch (thread_local) so
// that steady-state kernel calls do not allocate.
class ScratchBuf {
 public:
  ScratchBuf() = default;
  ScratchBuf(const ScratchBuf&) = delete;
  ScratchBuf& operator=(const ScratchBuf&) = delete;
  ~ScratchBuf() { std::free(p_); }

  // Returns a buffer of at least `n` floats (contents unspecified).
  float* get(std::size_t n) {
    if (n > cap_) {
      std::free(p_);
      std::size_t bytes = ((n * sizeof(float) + 63) / 64) * 64;
      p_ = static_cast<float*>(std::aligned_alloc(64, bytes));
      if (p_ == nullptr) throw std::bad_alloc();
      cap_ = bytes / sizeof(float);
    }
    return p_;
  }
  float* data() const { return p_; }
  float* zeroed(std::size_t n) {
    float* p = get(n);
    std::memset(p, 0, n * sizeof(float));
    return p;
  }

 private:
  float* p_ = nullptr;
  std::size_t cap_ = 0;
};

// View of a weight tensor [c_out, c_in, k, k] whose output-channel stride may exceed c_in*k*k
// (the image-channel block of a broadcast-conv weight): element (o,c,u,v) is
// w[o*os + (c*k + u)*k + v].
struct WeightView {
  const float* w;
  long os;
};

// col[(c*k+u)*k+v][i*OW+j] = x[c, i*s+u-p, j*s+v-p] (0 outside the image) for one image
// x [c_in, h, w]; col rows have stride ld (>= OW*OH).
void im2col(const float* x, const Conv2dGeom& g, int OH, int OW, float* col, long ld);
// Adjoint: dx[c, i*s+u-p, j*s+v-p] += col[(c*k+u)*k+v][i*OW+j] (inside the image only).
void col2im_add(const float* col, long ld, const Conv2dGeom& g, int OH, int OW, float* dx);

// Generic (any stride/pad) im2col + Eigen GEMM path (portable fallback).
void gemm_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                  bool accumulate);
void gemm_backward(const Conv2dGeom& g, const float* x, WeightView w, const float* dy, float* dx,
                   float* dw, long dw_os);

// AVX-512 register-tile kernels (conv_simd*.cpp, overview in conv_simd.cpp): a direct path for
// stride-1 convolutions with rows >= 16 wide (no im2col) and a packed path (im2col batched over
// images) for the rest. simd_available() is false when the library is built without AVX-512; the
// other two must then not be called.
bool simd_available();
void simd_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                  bool accumulate);
void simd_backward(const Conv2dGeom& g, const float* x, WeightView w, const float* dy, float* dx,
                   float* dw, long dw_os);
// The data gradient written over an uninitialised dx (dx = 0 + the gradient: bit for bit what
// zero-filling dx and accumulating gives) when the direct driver computes it for g; returns
// false and leaves dx alone otherwise (then the caller zero-fills and accumulates).
bool simd_backward_data_overwrite(const Conv2dGeom& g, WeightView w, const float* dy, float* dx);
// ConvTranspose2x2 on the same engines; requires simd_available() && simd_transpose_ok(h, w)
// (h*w a multiple of 16). Backward handles dx and dw (db is done by the caller).
bool simd_transpose_ok(int h, int w);
void simd_conv_transpose2x2_forward(int n, int c_in, int h, int w, int c_out, const float* x,
                                    const float* wt, const float* b, float* y);
void simd_conv_transpose2x2_backward(int n, int c_in, int h, int w, int c_out, const float* x,
                                     const float* wt, const float* dy, float* dx, float* dw);

// Dispatchers used by conv2d_* and the broadcast kernel. When accumulate is true y += conv(x)
// and b is ignored, otherwise y = conv(x) + b.
void conv_forward_impl(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                       bool accumulate);
void conv_backward_impl(const Conv2dGeom& g, const float* x, WeightView w, const float* dy,
                        float* dx, float* dw, long dw_os, float* db);

// db[o] += sum over n and pixels of dy[n,o,:] (dy [n, c_out, hw]).
void bias_backward(int n, int c_out, long hw, const float* dy, float* db);

}  // namespace laof::nn::kernels::detail
