// Convolution of concat(x_img, broadcast(z)): the image channels go through the ordinary conv
// kernels (with the image block of the weight), the spatially constant channels are folded into
// per-tap vectors T[o,u,v] = sum_c w[o,c_img+c,u,v] z[c] and summed over the taps that are valid
// at each output pixel. Validity of tap (u,v) at output (i,j) is "row i sees input row
// i*s+u-p" AND "column j sees input column j*s+v-p", so the valid set at (i,j) is the product of
// a u-range [ulo(i), uhi(i)) and a v-range [vlo(j), vhi(j)).
#include <algorithm>
#include <vector>

#include "nn/kernels/conv.h"
#include "nn/kernels/conv_detail.h"
#include "nn/kernels/flops.h"

namespace laof::nn::kernels {
namespace {

// A run of consecutive output rows or columns [b, e) that see the same valid tap range [lo, hi)
// (for k=3, pad=1, stride=1: first, interior, last).
struct Run {
  int b, e, lo, hi;
};

struct BroadcastScratch {
  std::vector<float> T, R, G, C, colsum;
  std::vector<Run> rows, cols;
};
thread_local BroadcastScratch t_bc;

// Sum of n floats with 16 independent partial sums (vectorisable, fixed order).
inline float sum_run(const float* p, int n) {
  float part[16] = {};
  int q = 0;
  for (; q + 16 <= n; q += 16) {
    for (int l = 0; l < 16; ++l) part[l] += p[q + l];
  }
  for (int l = 0; q < n; ++q, ++l) part[l] += p[q];
  float s = 0.0f;
  for (int l = 0; l < 16; ++l) s += part[l];
  return s;
}

// Valid tap range [lo, hi) for output index i: 0 <= i*s + u - p < size.
inline void tap_range(int i, int s, int p, int k, int size, int& lo, int& hi) {
  lo = std::max(0, p - i * s);
  hi = std::min(k, size + p - i * s);
  hi = std::max(hi, lo);
}

void make_runs(int n_out, int s, int p, int k, int size, std::vector<Run>& runs) {
  runs.clear();
  for (int i = 0; i < n_out; ++i) {
    int lo, hi;
    tap_range(i, s, p, k, size, lo, hi);
    if (!runs.empty() && runs.back().lo == lo && runs.back().hi == hi) {
      runs.back().e = i + 1;
    } else {
      runs.push_back(Run{i, i + 1, lo, hi});
    }
  }
}

void tap_ranges(const Conv2dGeom& g, BroadcastScratch& s) {
  make_runs(g.out_h(), g.stride, g.pad, g.k, g.h, s.rows);
  make_runs(g.out_w(), g.stride, g.pad, g.k, g.w, s.cols);
}

}  // namespace

namespace {
// The latent part as computed (flops.h): `passes` tap-table products 2 n c_out c_z k k, plus one
// add per output pixel (forward: y += T sums; backward: the rectangle sums G).
uint64_t broadcast_latent_flops(const Conv2dGeom& g, int c_z, unsigned passes) {
  const uint64_t n = static_cast<uint64_t>(g.n), co = static_cast<uint64_t>(g.c_out);
  return passes * 2ull * n * co * static_cast<uint64_t>(c_z) * static_cast<uint64_t>(g.k * g.k) +
         n * co * static_cast<uint64_t>(g.out_h()) * static_cast<uint64_t>(g.out_w());
}
}  // namespace

void conv2d_broadcast_forward(const Conv2dGeom& g, int c_img, const float* x_img, const float* z,
                              const float* w, const float* b, float* y) {
  BroadcastScratch& s = t_bc;
  const int k = g.k, kk = k * k, c_z = g.c_in - c_img;
  const int OH = g.out_h(), OW = g.out_w();
  const long P = static_cast<long>(OH) * OW;
  const long w_os = static_cast<long>(g.c_in) * kk;
  add_flops(conv2d_pass_flops(g, c_img) + broadcast_latent_flops(g, c_z, 1));
  tap_ranges(g, s);
  s.T.resize(static_cast<std::size_t>(g.c_out) * kk);
  s.R.resize(static_cast<std::size_t>(k));
  for (int n = 0; n < g.n; ++n) {
    // T[o][u*k+v] = sum_c w[o, c_img+c, u, v] * z[n, c]
    const float* zn = z + static_cast<long>(n) * c_z;
    for (int o = 0; o < g.c_out; ++o) {
      float* t = s.T.data() + o * kk;
      std::fill(t, t + kk, 0.0f);
      const float* wo = w + o * w_os + static_cast<long>(c_img) * kk;
      for (int c = 0; c < c_z; ++c) {
        const float zc = zn[c];
        for (int q = 0; q < kk; ++q) t[q] += wo[c * kk + q] * zc;
      }
    }
    float* yn = y + static_cast<long>(n) * g.c_out * P;
    for (int o = 0; o < g.c_out; ++o) {
      const float* t = s.T.data() + o * kk;
      const float bo = b != nullptr ? b[o] : 0.0f;
      for (const Run& rr : s.rows) {
        // R[v] = sum over the valid u of this row run.
        for (int v = 0; v < k; ++v) {
          float r = 0.0f;
          for (int u = rr.lo; u < rr.hi; ++u) r += t[u * k + v];
          s.R[v] = r;
        }
        float* row0 = yn + o * P + static_cast<long>(rr.b) * OW;
        for (const Run& cr : s.cols) {
          float val = bo;
          for (int v = cr.lo; v < cr.hi; ++v) val += s.R[v];
          std::fill(row0 + cr.b, row0 + cr.e, val);
        }
        for (int i = rr.b + 1; i < rr.e; ++i) std::copy(row0, row0 + OW, row0 + (i - rr.b) * OW);
      }
    }
  }
  if (c_img > 0) {
    Conv2dGeom gi = g;
    gi.c_in = c_img;
    detail::conv_forward_impl(gi, x_img, detail::WeightView{w, w_os}, nullptr, y, true);
  }
}

void conv2d_broadcast_backward(const Conv2dGeom& g, int c_img, const float* x_img, const float* z,
                               const float* w, const float* dy, float* dx_img, float* dz, float* dw,
                               float* db) {
  const int k = g.k, kk = k * k, c_z = g.c_in - c_img;
  const int OH = g.out_h(), OW = g.out_w();
  const long P = static_cast<long>(OH) * OW;
  const long w_os = static_cast<long>(g.c_in) * kk;
  const unsigned img_passes = (dx_img != nullptr ? 1u : 0u) + (dw != nullptr ? 1u : 0u);
  const unsigned z_passes = (dz != nullptr ? 1u : 0u) + (dw != nullptr ? 1u : 0u);
  add_flops(conv2d_pass_flops(g, c_img) * img_passes +
            (z_passes > 0 ? broadcast_latent_flops(g, c_z, z_passes) : 0));
  if (db != nullptr) detail::bias_backward(g.n, g.c_out, P, dy, db);
  if (c_img > 0 && (dx_img != nullptr || dw != nullptr)) {
    Conv2dGeom gi = g;
    gi.c_in = c_img;
    detail::conv_backward_impl(gi, x_img, detail::WeightView{w, w_os}, dy, dx_img, dw, w_os,
                               nullptr);
  }
  if (c_z == 0 || (dz == nullptr && dw == nullptr)) return;
  BroadcastScratch& s = t_bc;
  tap_ranges(g, s);
  s.G.resize(static_cast<std::size_t>(g.c_out) * kk);
  s.C.resize(static_cast<std::size_t>(k));
  s.colsum.resize(static_cast<std::size_t>(OW));
  float* cs = s.colsum.data();
  for (int n = 0; n < g.n; ++n) {
    const float* dyn = dy + static_cast<long>(n) * g.c_out * P;
    for (int o = 0; o < g.c_out; ++o) {
      float* G = s.G.data() + o * kk;
      std::fill(G, G + kk, 0.0f);
      for (const Run& rr : s.rows) {
        if (rr.lo >= rr.hi) continue;
        // Column sums over the rows of this run, then C[v] = sum over the columns where v is valid.
        const float* row = dyn + o * P + static_cast<long>(rr.b) * OW;
        std::copy(row, row + OW, cs);
        for (int i = rr.b + 1; i < rr.e; ++i) {
          row += OW;
          for (int j = 0; j < OW; ++j) cs[j] += row[j];
        }
        std::fill(s.C.begin(), s.C.end(), 0.0f);
        for (const Run& cr : s.cols) {
          const float sum = sum_run(cs + cr.b, cr.e - cr.b);
          for (int v = cr.lo; v < cr.hi; ++v) s.C[v] += sum;
        }
        for (int u = rr.lo; u < rr.hi; ++u) {
          for (int v = 0; v < k; ++v) G[u * k + v] += s.C[v];
        }
      }
    }
    const float* zn = z + static_cast<long>(n) * c_z;
    if (dz != nullptr) {
      float* dzn = dz + static_cast<long>(n) * c_z;
      for (int c = 0; c < c_z; ++c) {
        float acc = 0.0f;
        for (int o = 0; o < g.c_out; ++o) {
          const float* wo = w + o * w_os + static_cast<long>(c_img + c) * kk;
          const float* G = s.G.data() + o * kk;
          for (int q = 0; q < kk; ++q) acc += wo[q] * G[q];
        }
        dzn[c] += acc;
      }
    }
    if (dw != nullptr) {
      for (int o = 0; o < g.c_out; ++o) {
        const float* G = s.G.data() + o * kk;
        float* dwo = dw + o * w_os + static_cast<long>(c_img) * kk;
        for (int c = 0; c < c_z; ++c) {
          const float zc = zn[c];
          for (int q = 0; q < kk; ++q) dwo[c * kk + q] += zc * G[q];
        }
      }
    }
  }
}

}  // namespace laof::nn::kernels
