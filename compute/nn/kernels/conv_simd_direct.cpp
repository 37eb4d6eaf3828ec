// Direct driver of the AVX-512 convolution kernels (stride 1, no im2col; see
// conv_simd_drivers.h): the engines read zero-padded copies of each image's planes (PadPlan),
// taps at c*plane + u*Wp + v. The forward pass and the data gradient are correlations on the
// forward engine; the weight gradient uses the pixel-lane or the GEMM form of the
// weight-gradient engine (use_pixel_lanes_dw).
#include <algorithm>
#include <cstddef>
#include <vector>

#include "nn/kernels/conv_simd_drivers.h"
#include "nn/kernels/conv_simd_forward.h"
#include "nn/kernels/conv_simd_weight_grad.h"

#if defined(__AVX512F__)

namespace laof::nn::kernels::detail::simd {
namespace {

// Zero-padded source planes for stride-1 correlations.

struct PadPlan {
  int C = 0, Hs = 0, Ws = 0, k = 0, pad = 0;
  int OH = 0, OW = 0;       // correlation output as OH rows of OW pixels
  int Hp = 0;               // padded rows
  long Wp = 0;              // padded row stride (floats)
  long plane = 0;           // floats per channel plane
  bool flat = false;        // 1x1 without padding: the plane is a flat run of Hs*Ws pixels
  bool direct_src = false;  // flat and 16-aligned: read the source in place, no copy
};

PadPlan make_pad_plan(int C, int Hs, int Ws, int k, int pad) {
  PadPlan p;
  p.C = C;
  p.Hs = Hs;
  p.Ws = Ws;
  p.k = k;
  p.pad = pad;
  p.flat = (k == 1 && pad == 0);
  if (p.flat) {
    const long hw = static_cast<long>(Hs) * Ws;
    // View the flat plane as rows of 64 pixels when possible (bounded chunks for dW).
    if (hw % 64 == 0) {
      p.OH = static_cast<int>(hw / 64);
      p.OW = 64;
    } else {
      p.OH = 1;
      p.OW = static_cast<int>(hw);
    }
    p.Hp = p.OH;
    p.Wp = p.OW;
    p.plane = round_up(hw, kLanes);
    p.direct_src = (hw % kLanes == 0);
  } else {
    p.OH = Hs + 2 * pad - k + 1;
    p.OW = Ws + 2 * pad - k + 1;
    p.Hp = Hs + 2 * pad;
    // A vector at output column j0 (multiple of 16) reads padded columns up to j0 + 15 + k - 1:
    // keep every such read inside the row.
    p.Wp = std::max<long>(Ws + 2 * pad, round_up(p.OW, kLanes) + k - 1);
    p.plane = round_up(p.Hp * p.Wp, kLanes);
  }
  return p;
}

// Floats to allocate for one padded image (a little slack for 4-float B loads past the end).
long padded_floats(const PadPlan& p) {
  return p.C * p.plane + kLanes;
}

// One image as the kernels read it: `src` itself when the plan reads the source directly,
// else a copy in `dst` with the zero border (and the slack) around each channel.
const float* padded_input(const PadPlan& p, const float* src, float* dst) {
  if (p.direct_src) return src;
  const long hw = static_cast<long>(p.Hs) * p.Ws;
  for (int c = 0; c < p.C; ++c) {
    const float* s = src + c * hw;
    float* d = dst + c * p.plane;
    if (p.flat) {
      std::copy(s, s + hw, d);
      std::fill(d + hw, d + p.plane, 0.0f);
      continue;
    }
    std::fill(d, d + p.pad * p.Wp, 0.0f);
    float* row = d + p.pad * p.Wp;
    for (int r = 0; r < p.Hs; ++r, row += p.Wp) {
      std::fill(row, row + p.pad, 0.0f);
      std::copy(s + static_cast<long>(r) * p.Ws, s + static_cast<long>(r + 1) * p.Ws, row + p.pad);
      std::fill(row + p.pad + p.Ws, row + p.Wp, 0.0f);
    }
    std::fill(row, d + p.plane, 0.0f);
  }
  std::fill(dst + p.C * p.plane, dst + padded_floats(p), 0.0f);
  return dst;
}

// Tap offsets for a k x k correlation over C padded planes: t = (c*k + u)*k + v.
void pad_taps(const PadPlan& p, std::vector<long>& toff) {
  toff.resize(static_cast<std::size_t>(p.C) * p.k * p.k);
  for (int c = 0; c < p.C; ++c) {
    for (int u = 0; u < p.k; ++u) {
      for (int v = 0; v < p.k; ++v) toff[(c * p.k + u) * p.k + v] = c * p.plane + u * p.Wp + v;
    }
  }
}

void pad_slots(const PadPlan& p, std::vector<Slot>& slots) {
  slots.clear();
  for (int r = 0; r < p.OH; ++r) {
    for (int j = 0; j < p.OW; j += kLanes) {
      slots.push_back(Slot{r * p.Wp + j, static_cast<long>(r) * p.OW + j, lane_mask(p.OW - j)});
    }
  }
}

struct DirectScratch {
  FwdPlan fwd;
  ScratchBuf src, wide;
  std::vector<Slot> slots;
  std::vector<long> toff;
};
thread_local DirectScratch t_direct;

// out[img] (+)= correlation of the padded src[img] for every image.
template <class WVal>
void direct_correlate(const PadPlan& p, int n, const float* src, long src_is, int cout, WVal wval,
                      float* out, long out_is, const float* bias, bool accumulate) {
  DirectScratch& s = t_direct;
  s.fwd.T = p.C * p.k * p.k;
  pad_taps(p, s.fwd.toff);
  pad_slots(p, s.slots);
  const int ns = static_cast<int>(s.slots.size());
  pack_weights(s.fwd, cout, ns, wval);
  const long ocs = static_cast<long>(p.OH) * p.OW;
  float* padded = p.direct_src ? nullptr : s.src.get(static_cast<std::size_t>(padded_floats(p)));
  for (int i = 0; i < n; ++i) {
    const float* in = padded_input(p, src + i * src_is, padded);
    run_fwd(s.fwd, in, s.slots.data(), ns, out + i * out_is, ocs, bias, accumulate);
  }
}

// Output rows per chunk of the pixel-lane weight gradient: the chunk's source rows (all input
// channels, k-1 halo rows included) stay in L1 across all tiles.
int pixel_chunk_rows(const Conv2dGeom& g, const PadPlan& p) {
  const long chunk_bytes = 24L << 10;
  const long row_bytes = static_cast<long>(g.c_in) * p.Wp * static_cast<long>(sizeof(float));
  return static_cast<int>(
      std::clamp<long>(chunk_bytes / std::max<long>(1, row_bytes) - (p.k - 1), 1, p.OH));
}

// Pixel lanes win when few output channels would leave GEMM-form lanes idle, or when a chunk
// holds enough slots to amortise loading/storing the accumulator tiles (few input channels).
bool use_pixel_lanes_dw(const Conv2dGeom& g, const PadPlan& p) {
  const long slots_per_chunk =
      static_cast<long>(pixel_chunk_rows(g, p)) * ((p.OW + kLanes - 1) / kLanes);
  return g.c_out <= 8 || slots_per_chunk >= 32;
}

void direct_backward_weight_pixel(const Conv2dGeom& g, const PadPlan& p, const float* x,
                                  const float* dy, float* dw, long dw_os) {
  DirectScratch& s = t_direct;
  const int T = g.c_in * g.k * g.k;
  const long xs = static_cast<long>(g.c_in) * g.h * g.w;
  const long P = static_cast<long>(p.OH) * p.OW;
  const long ys = g.c_out * P;
  pad_taps(p, s.toff);
  pad_slots(p, s.slots);
  const int spr = (p.OW + kLanes - 1) / kLanes;  // slots per output row
  const int rch = pixel_chunk_rows(g, p);
  const long wd_os = static_cast<long>(T + kPixKT[1]) * kLanes;
  float* wd = s.wide.zeroed(static_cast<std::size_t>(g.c_out * wd_os));
  float* padded = p.direct_src ? nullptr : s.src.get(static_cast<std::size_t>(padded_floats(p)));
  for (int i = 0; i < g.n; ++i) {
    const float* in = padded_input(p, x + i * xs, padded);
    const float* dyi = dy + i * ys;
    for (int r0 = 0; r0 < p.OH; r0 += rch) {
      const int rows = std::min(rch, p.OH - r0);
      const Slot* sl = s.slots.data() + static_cast<long>(r0) * spr;
      for (int o0 = 0; o0 < g.c_out; o0 += 4) {
        const int mo = std::min(4, g.c_out - o0);
        dw_pixel_block(mo, T, s.toff.data(), in, dyi + o0 * P, P, sl, rows * spr, wd + o0 * wd_os,
                       wd_os);
      }
    }
  }
  for (int o = 0; o < g.c_out; ++o) {
    for (int t = 0; t < T; ++t) {
      dw[o * dw_os + t] += hsum(_mm512_load_ps(wd + o * wd_os + t * kLanes));
    }
  }
}

}  // namespace

bool direct_ok(const Conv2dGeom& g) {
  if (g.stride != 1 || g.pad > g.k - 1) return false;
  if (g.k == 1 && g.pad == 0) return static_cast<long>(g.h) * g.w >= 64;
  return g.out_w() >= 16 && g.w >= 16;
}

void direct_forward(const Conv2dGeom& g, const float* x, WeightView w, const float* b, float* y,
                    bool accumulate) {
  const PadPlan p = make_pad_plan(g.c_in, g.h, g.w, g.k, g.pad);
  const long xs = static_cast<long>(g.c_in) * g.h * g.w;
  const long ys = static_cast<long>(g.c_out) * g.out_h() * g.out_w();
  auto wval = [&](int o, int t) { return w.w[o * w.os + t]; };
  direct_correlate(p, g.n, x, xs, g.c_out, wval, y, ys, b, accumulate);
}

// dx = full correlation of dy (padded by k-1-pad) with the flipped, transposed kernel.
void direct_backward_data(const Conv2dGeom& g, WeightView w, const float* dy, float* dx,
                          bool accumulate) {
  const int k = g.k, kk = k * k;
  const PadPlan p = make_pad_plan(g.c_out, g.out_h(), g.out_w(), k, k - 1 - g.pad);
  const long dys = static_cast<long>(g.c_out) * g.out_h() * g.out_w();
  const long dxs = static_cast<long>(g.c_in) * g.h * g.w;
  // Tap t = (o*k + u)*k + v reads w[o, c, k-1-u, k-1-v].
  auto wval = [&](int c, int t) {
    const int o = t / kk, uv = t % kk;
    return w.w[o * w.os + c * kk + (kk - 1 - uv)];
  };
  direct_correlate(p, g.n, dy, dys, g.c_in, wval, dx, dxs, nullptr, accumulate);
}

void direct_backward_weight(const Conv2dGeom& g, const float* x, const float* dy, float* dw,
                            long dw_os) {
  DirectScratch& s = t_direct;
  const PadPlan p = make_pad_plan(g.c_in, g.h, g.w, g.k, g.pad);
  if (use_pixel_lanes_dw(g, p)) {
    direct_backward_weight_pixel(g, p, x, dy, dw, dw_os);
    return;
  }
  const int T = g.c_in * g.k * g.k;
  const long xs = static_cast<long>(g.c_in) * g.h * g.w;
  const long P = static_cast<long>(p.OH) * p.OW;
  const long ys = g.c_out * P;
  pad_taps(p, s.toff);
  DwAccumulator acc(T, g.c_out, p.OW);
  float* padded = p.direct_src ? nullptr : s.src.get(static_cast<std::size_t>(padded_floats(p)));
  for (int i = 0; i < g.n; ++i) {
    const float* in = padded_input(p, x + i * xs, padded);
    acc.add(in, s.toff.data(), p.Wp, dy + i * ys, P, p.OW, p.OH);
  }
  acc.finish(dw, dw_os);
}

}  // namespace laof::nn::kernels::detail::simd

#endif  // __AVX512F__
