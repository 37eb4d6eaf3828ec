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

namespace laof::nn::kernels {
namespace {

struct BroadcastScratch {
  std::vector<float> T, R, G, C;
  std::vector<int> rlo, rhi, clo, chi;
};
thread_local BroadcastScratch t_bc;

// Valid tap range [lo, hi) for output index i: 0 <= i*s + u - p < size.
inline void tap_range(int i, int s, int p, int k, int size, int& lo, int& hi) {
  lo = std::max(0, p - i * s);
  hi = std::min(k, size + p - i * s);
  hi = std::max(hi, lo);
}

void tap_ranges(const Conv2dGeom& g, BroadcastScratch& s) {
  const int OH = g.out_h(), OW = g.out_w();
  s.rlo.resize(static_cast<std::size_t>(OH));
  s.rhi.resize(static_cast<std::size_t>(OH));
  s.clo.resize(static_cast<std::size_t>(OW));
  s.chi.resize(static_cast<std::size_t>(OW));
  for (int i = 0; i < OH; ++i) tap_range(i, g.stride, g.pad, g.k, g.h, s.rlo[i], s.rhi[i]);
  for (int j = 0; j < OW; ++j) tap_range(j, g.stride, g.pad, g.k, g.w, s.clo[j], s.chi[j]);
}

}  // namespace

void conv2d_broadcast_forward(const Conv2dGeom& g, int c_img, const float* x_img, const float* z,
                              const float* w, const float* b, float* y) {
  BroadcastScratch& s = t_bc;
  const int k = g.k, kk = k * k, c_z = g.c_in - c_img;
  const int OH = g.out_h(), OW = g.out_w();
  const long P = static_cast<long>(OH) * OW;
  const long w_os = static_cast<long>(g.c_in) * kk;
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
      for (int i = 0; i < OH; ++i) {
        // R[v] = sum over the valid u of row i.
        for (int v = 0; v < k; ++v) {
          float r = 0.0f;
          for (int u = s.rlo[i]; u < s.rhi[i]; ++u) r += t[u * k + v];
          s.R[v] = r;
        }
        float* row = yn + o * P + static_cast<long>(i) * OW;
        int plo = -1, phi = -1;
        float val = 0.0f;
        for (int j = 0; j < OW; ++j) {
          if (s.clo[j] != plo || s.chi[j] != phi) {
            plo = s.clo[j];
            phi = s.chi[j];
            val = bo;
            for (int v = plo; v < phi; ++v) val += s.R[v];
          }
          row[j] = val;
        }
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
                               const float* w, const float* dy, float* dx_img, float* dz,
                               float* dw, float* db) {
  const int k = g.k, kk = k * k, c_z = g.c_in - c_img;
  const int OH = g.out_h(), OW = g.out_w();
  const long P = static_cast<long>(OH) * OW;
  const long w_os = static_cast<long>(g.c_in) * kk;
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
  // Columns whose valid v-range is the full [vmin_lo, vmax_hi) "core" are summed once per row.
  for (int n = 0; n < g.n; ++n) {
    const float* dyn = dy + static_cast<long>(n) * g.c_out * P;
    for (int o = 0; o < g.c_out; ++o) {
      float* G = s.G.data() + o * kk;
      std::fill(G, G + kk, 0.0f);
      for (int i = 0; i < OH; ++i) {
        if (s.rlo[i] >= s.rhi[i]) continue;
        const float* row = dyn + o * P + static_cast<long>(i) * OW;
        // C[v] = sum of row over the columns j where tap v is valid.
        std::fill(s.C.begin(), s.C.end(), 0.0f);
        int j = 0;
        while (j < OW) {
          const int lo = s.clo[j], hi = s.chi[j];
          int e = j;
          float part[8] = {};
          int l = 0;
          for (; e < OW && s.clo[e] == lo && s.chi[e] == hi; ++e) {
            part[l] += row[e];
            l = (l + 1) & 7;
          }
          const float sum = ((part[0] + part[1]) + (part[2] + part[3])) +
                            ((part[4] + part[5]) + (part[6] + part[7]));
          for (int v = lo; v < hi; ++v) s.C[v] += sum;
          j = e;
        }
        for (int u = s.rlo[i]; u < s.rhi[i]; ++u) {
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
