// Packed driver of the AVX-512 convolution kernels (any geometry the direct driver does not
// take; see conv_simd_drivers.h): im2col of a batch of images into a flat [K, N] panel, the
// forward engine against it (y = W col, dcol = W^T dY then col2im), and the GEMM form of the
// weight-gradient engine over the panel viewed as rows of kPanelCols pixels.
#include <algorithm>
#include <cstddef>
#include <optional>
#include <vector>

#include "nn/kernels/conv_simd_drivers.h"
#include "nn/kernels/conv_simd_forward.h"
#include "nn/kernels/conv_simd_weight_grad.h"

#if defined(__AVX512F__)

namespace laof::nn::kernels::detail::simd {
namespace {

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

}  // namespace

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

}  // namespace laof::nn::kernels::detail::simd

#endif  // __AVX512F__
