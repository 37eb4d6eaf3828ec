// ConvTranspose2d with kernel 2, stride 2, no padding. With AVX-512 and h*w % 16 == 0 the
// register-tile engines do the work (conv_simd_transpose.cpp); otherwise Eigen GEMMs over batches
// of images:
//   Y'[(o,a,b), p] = sum_c wt[c,(o,a,b)] * X[c, p]      (Y' = Wt^T X, p = pixel of x)
// followed by a depth-to-space scatter y[o, 2i+a, 2j+b] = Y'[(o,a,b), i*w+j] + bias[o].
// Backward gathers dY' (space-to-depth of dy) and uses dX = Wt dY', dWt += X dY'^T.
// GCC 12's AVX-512 intrinsics (used by Eigen's packet math) self-initialise "undefined"
// vectors, which -Wuninitialized reports at -O1/-O2 (GCC bug 105593); the state below covers
// only the headers included here.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <Eigen/Core>
#pragma GCC diagnostic pop
#include <algorithm>

#include "nn/kernels/conv.h"
#include "nn/kernels/conv_detail.h"
#include "nn/kernels/flops.h"

namespace laof::nn::kernels {
namespace {

using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Map = Eigen::Map<RowMat>;
using ConstMap = Eigen::Map<const RowMat>;

struct TransposeScratch {
  detail::ScratchBuf xb, yb;
};
thread_local TransposeScratch t_tr;

int batch_images(int n, long P) {
  return static_cast<int>(std::clamp<long>((1024 + P - 1) / P, 1, n));
}

// Gathers images [i0, i0+cnt) of a [n, C, P] tensor into a [C, cnt*P] matrix.
void gather(const float* src, int C, long P, int i0, int cnt, float* dst) {
  const long N = cnt * P;
  for (int j = 0; j < cnt; ++j) {
    for (int c = 0; c < C; ++c) {
      const float* s = src + ((static_cast<long>(i0) + j) * C + c) * P;
      std::copy(s, s + P, dst + c * N + j * P);
    }
  }
}

}  // namespace

void conv_transpose2x2_forward(int n, int c_in, int h, int w, int c_out, const float* x,
                               const float* wt, const float* b, float* y) {
  add_flops(8ull * static_cast<uint64_t>(n) * static_cast<uint64_t>(c_in) *
            static_cast<uint64_t>(c_out) * static_cast<uint64_t>(h) * static_cast<uint64_t>(w));
  if (detail::simd_available() && detail::simd_transpose_ok(h, w)) {
    detail::simd_conv_transpose2x2_forward(n, c_in, h, w, c_out, x, wt, b, y);
    return;
  }
  const long P = static_cast<long>(h) * w;
  const long M = 4L * c_out;
  const int nb = batch_images(n, P);
  float* xb = nb > 1 ? t_tr.xb.get(static_cast<std::size_t>(c_in * P * nb)) : nullptr;
  float* yb = t_tr.yb.get(static_cast<std::size_t>(M * P * nb));
  ConstMap wm(wt, c_in, M);
  const long ys = c_out * 4 * P;
  for (int i0 = 0; i0 < n; i0 += nb) {
    const int cnt = std::min(nb, n - i0);
    const long N = cnt * P;
    const float* xs = x + static_cast<long>(i0) * c_in * P;
    if (cnt > 1) {
      gather(x, c_in, P, i0, cnt, xb);
      xs = xb;
    }
    Map(yb, M, N).noalias() = wm.transpose() * ConstMap(xs, c_in, N);
    for (int j = 0; j < cnt; ++j) {
      for (int o = 0; o < c_out; ++o) {
        const float bo = b != nullptr ? b[o] : 0.0f;
        float* yo = y + (i0 + j) * ys + o * 4 * P;
        const float* r00 = yb + (o * 4 + 0) * N + j * P;
        const float* r01 = yb + (o * 4 + 1) * N + j * P;
        const float* r10 = yb + (o * 4 + 2) * N + j * P;
        const float* r11 = yb + (o * 4 + 3) * N + j * P;
        for (int i = 0; i < h; ++i) {
          float* top = yo + (2L * i) * (2 * w);
          float* bot = top + 2 * w;
          const long q = static_cast<long>(i) * w;
          for (int jj = 0; jj < w; ++jj) {
            top[2 * jj] = r00[q + jj] + bo;
            top[2 * jj + 1] = r01[q + jj] + bo;
            bot[2 * jj] = r10[q + jj] + bo;
            bot[2 * jj + 1] = r11[q + jj] + bo;
          }
        }
      }
    }
  }
}

void conv_transpose2x2_backward(int n, int c_in, int h, int w, int c_out, const float* x,
                                const float* wt, const float* dy, float* dx, float* dw, float* db) {
  add_flops(8ull * static_cast<uint64_t>(n) * static_cast<uint64_t>(c_in) *
            static_cast<uint64_t>(c_out) * static_cast<uint64_t>(h) * static_cast<uint64_t>(w) *
            ((dx != nullptr ? 1u : 0u) + (dw != nullptr ? 1u : 0u)));
  const long P = static_cast<long>(h) * w;
  const long M = 4L * c_out;
  if (db != nullptr) detail::bias_backward(n, c_out, 4 * P, dy, db);
  if (dx == nullptr && dw == nullptr) return;
  if (detail::simd_available() && detail::simd_transpose_ok(h, w)) {
    detail::simd_conv_transpose2x2_backward(n, c_in, h, w, c_out, x, wt, dy, dx, dw);
    return;
  }
  const int nb = batch_images(n, P);
  float* xb = t_tr.xb.get(static_cast<std::size_t>(c_in * P * nb));
  float* yb = t_tr.yb.get(static_cast<std::size_t>(M * P * nb));
  const long ys = c_out * 4 * P;
  for (int i0 = 0; i0 < n; i0 += nb) {
    const int cnt = std::min(nb, n - i0);
    const long N = cnt * P;
    // dY' [(o,a,b), N]: space-to-depth of dy.
    for (int j = 0; j < cnt; ++j) {
      for (int o = 0; o < c_out; ++o) {
        const float* dyo = dy + (i0 + j) * ys + o * 4 * P;
        float* r00 = yb + (o * 4 + 0) * N + j * P;
        float* r01 = yb + (o * 4 + 1) * N + j * P;
        float* r10 = yb + (o * 4 + 2) * N + j * P;
        float* r11 = yb + (o * 4 + 3) * N + j * P;
        for (int i = 0; i < h; ++i) {
          const float* top = dyo + (2L * i) * (2 * w);
          const float* bot = top + 2 * w;
          const long q = static_cast<long>(i) * w;
          for (int jj = 0; jj < w; ++jj) {
            r00[q + jj] = top[2 * jj];
            r01[q + jj] = top[2 * jj + 1];
            r10[q + jj] = bot[2 * jj];
            r11[q + jj] = bot[2 * jj + 1];
          }
        }
      }
    }
    ConstMap dym(yb, M, N);
    if (dw != nullptr) {
      const float* xs = x + static_cast<long>(i0) * c_in * P;
      if (cnt > 1) {
        gather(x, c_in, P, i0, cnt, xb);
        xs = xb;
      }
      Map(dw, c_in, M).noalias() += ConstMap(xs, c_in, N) * dym.transpose();
    }
    if (dx != nullptr) {
      if (cnt == 1) {
        Map(dx + static_cast<long>(i0) * c_in * P, c_in, N).noalias() +=
            ConstMap(wt, c_in, M) * dym;
      } else {
        Map(xb, c_in, N).noalias() = ConstMap(wt, c_in, M) * dym;
        for (int j = 0; j < cnt; ++j) {
          for (int c = 0; c < c_in; ++c) {
            float* d = dx + ((static_cast<long>(i0) + j) * c_in + c) * P;
            const float* s = xb + c * N + j * P;
            for (long q = 0; q < P; ++q) d[q] += s[q];
          }
        }
      }
    }
  }
}

}  // namespace laof::nn::kernels
