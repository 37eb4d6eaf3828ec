#include "nn/ops/pool.h"

#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>

namespace laof::nn {

Var max_pool2d(Graph& g, Var x, int k, int stride, int pad) {
  const Tensor& xv = g.value(x);
  if (xv.rank() != 4)
    throw std::invalid_argument("max_pool2d: x must be NCHW, got " + to_string(xv.shape()));
  if (k <= 0 || stride <= 0 || pad < 0 || 2 * pad > k)
    throw std::invalid_argument("max_pool2d: bad k/stride/pad");
  const int n = xv.dim(0), c = xv.dim(1), h = xv.dim(2), w = xv.dim(3);
  const int oh = (h + 2 * pad - k) / stride + 1, ow = (w + 2 * pad - k) / stride + 1;
  if (oh <= 0 || ow <= 0) throw std::invalid_argument("max_pool2d: input too small");
  Tensor y = Tensor::empty({n, c, oh, ow});
  const bool rg = g.requires_grad(x);
  // argmax[i] = index within the input plane of the chosen element for output i.
  auto argmax = std::make_shared<std::vector<int>>(rg ? static_cast<size_t>(y.size()) : 0);
  for (int64_t plane = 0; plane < static_cast<int64_t>(n) * c; ++plane) {
    const float* xp = xv.data() + plane * h * w;
    float* yp = y.data() + plane * oh * ow;
    int* ap = rg ? argmax->data() + plane * oh * ow : nullptr;
    for (int i = 0; i < oh; ++i) {
      const int r0 = i * stride - pad;
      for (int j = 0; j < ow; ++j) {
        const int c0 = j * stride - pad;
        float best = -std::numeric_limits<float>::infinity();
        int best_idx = -1;
        for (int u = std::max(r0, 0); u < std::min(r0 + k, h); ++u)
          for (int v = std::max(c0, 0); v < std::min(c0 + k, w); ++v) {
            const float val = xp[u * w + v];
            if (best_idx < 0 || val > best) {
              best = val;
              best_idx = u * w + v;
            }
          }
        yp[i * ow + j] = best;
        if (ap) ap[i * ow + j] = best_idx;
      }
    }
  }
  const int64_t in_plane = static_cast<int64_t>(h) * w, out_plane = static_cast<int64_t>(oh) * ow;
  return g.record(std::move(y), rg, [x, argmax, in_plane, out_plane](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    float* dx = gr.grad(x).data();
    const int64_t planes = gr.value(self).size() / out_plane;
    for (int64_t p = 0; p < planes; ++p)
      for (int64_t i = 0; i < out_plane; ++i)
        dx[p * in_plane + (*argmax)[static_cast<size_t>(p * out_plane + i)]] +=
            dy[p * out_plane + i];
  });
}

}  // namespace laof::nn
