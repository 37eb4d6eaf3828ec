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

// Generic (any stride/pad) im2col + Eigen GEMM path.
void gemm_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                  bool accumulate);
void gemm_backward(const Conv2dGeom& g, const float* x, WeightView w, const float* dy, float* dx,
                   float* dw, long dw_os);

// Direct AVX-512 path for stride-1 convolutions with wide enough rows. direct_ok() says whether
// the geometry is handled; the others must only be called when it returns true.
bool direct_ok(const Conv2dGeom& g);
void direct_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                    bool accumulate);
void direct_backward_data(const Conv2dGeom& g, WeightView w, const float* dy, float* dx);
void direct_backward_weight(const Conv2dGeom& g, const float* x, const float* dy, float* dw,
                            long dw_os);

// Dispatchers used by conv2d_* and the broadcast kernel. When accumulate is true y += conv(x)
// and b is ignored, otherwise y = conv(x) + b.
void conv_forward_impl(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                       bool accumulate);
void conv_backward_impl(const Conv2dGeom& g, const float* x, WeightView w, const float* dy,
                        float* dx, float* dw, long dw_os, float* db);

// db[o] += sum over n and pixels of dy[n,o,:] (dy [n, c_out, hw]).
void bias_backward(int n, int c_out, long hw, const float* dy, float* db);

}  // namespace laof::nn::kernels::detail
