// max_pool2d against a plain scan written here (the first maximum of each window in row-major
// order, strict `>`, so a NaN never replaces a number), bit for bit, values and gradients, on
// every geometry the vectorised stride-2 path and the scalar path handle: odd and even sizes,
// rows narrower and wider than 16 outputs, ties, NaN and -inf.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "nn/graph.h"
#include "nn/ops/pool.h"
#include "nn/rng.h"

namespace laof::nn {
namespace {

struct Reference {
  std::vector<float> y, dx;
};

Reference reference_pool(const Tensor& x, int k, int s, int p, const Tensor& dy) {
  const int n = x.dim(0), c = x.dim(1), h = x.dim(2), w = x.dim(3);
  const int oh = (h + 2 * p - k) / s + 1, ow = (w + 2 * p - k) / s + 1;
  Reference r;
  r.y.assign(static_cast<size_t>(n) * c * oh * ow, 0.f);
  r.dx.assign(static_cast<size_t>(x.size()), 0.f);
  for (int plane = 0; plane < n * c; ++plane)
    for (int i = 0; i < oh; ++i)
      for (int j = 0; j < ow; ++j) {
        float best = 0.f;
        int at = -1;
        for (int u = i * s - p; u < i * s - p + k; ++u)
          for (int v = j * s - p; v < j * s - p + k; ++v) {
            if (u < 0 || u >= h || v < 0 || v >= w) continue;
            const float val = x[static_cast<int64_t>(plane) * h * w + u * w + v];
            if (at < 0 || val > best) {
              best = val;
              at = u * w + v;
            }
          }
        const int64_t o = (static_cast<int64_t>(plane) * oh + i) * ow + j;
        r.y[static_cast<size_t>(o)] = best;
        r.dx[static_cast<size_t>(static_cast<int64_t>(plane) * h * w + at)] += dy[o];
      }
  return r;
}

bool same_bits(float a, float b) {
  if (std::isnan(a) && std::isnan(b)) return true;
  uint32_t ua, ub;
  std::memcpy(&ua, &a, 4);
  std::memcpy(&ub, &b, 4);
  return ua == ub;
}

TEST(MaxPoolReference, EveryGeometryBitForBit) {
  struct Geom {
    int k, s, p;
  };
  const Geom geoms[] = {{3, 2, 1}, {2, 2, 0}, {3, 2, 0}, {2, 2, 1}, {3, 1, 1}, {2, 1, 0}};
  const int sizes[] = {1, 2, 3, 4, 5, 7, 8, 9, 16, 17, 31, 32, 33, 34, 35, 64, 65};
  CounterRng rng(99, {1, 2});
  int checked = 0;
  for (const Geom& ge : geoms)
    for (int h : sizes)
      for (int w : sizes) {
        if ((h + 2 * ge.p - ge.k) < 0 || (w + 2 * ge.p - ge.k) < 0) continue;
        Tensor x = Tensor::empty({2, 2, h, w});
        for (int64_t i = 0; i < x.size(); ++i) {
          const uint64_t r = rng.uniform_index(40);
          // Few levels (ties), some NaN and -inf.
          x[i] = r == 0   ? std::numeric_limits<float>::quiet_NaN()
                 : r == 1 ? -std::numeric_limits<float>::infinity()
                          : static_cast<float>(r % 7) - 3.f;
        }
        ParamStore store;
        std::vector<float> none;
        Graph g(store, none.data(), none.data(), none.data(), nullptr, Mode::kTrain);
        Var xv = g.leaf(x);
        Var y = max_pool2d(g, xv, ge.k, ge.s, ge.p);
        Tensor dy = Tensor::empty(g.value(y).shape());
        for (int64_t i = 0; i < dy.size(); ++i) dy[i] = 0.25f * static_cast<float>(i % 13) + 1.f;
        g.backward(y, dy);
        const Reference ref = reference_pool(x, ge.k, ge.s, ge.p, dy);
        const std::string where = "k" + std::to_string(ge.k) + " s" + std::to_string(ge.s) + " p" +
                                  std::to_string(ge.p) + " " + std::to_string(h) + "x" +
                                  std::to_string(w);
        ASSERT_EQ(static_cast<size_t>(g.value(y).size()), ref.y.size()) << where;
        for (size_t i = 0; i < ref.y.size(); ++i)
          ASSERT_TRUE(same_bits(g.value(y)[static_cast<int64_t>(i)], ref.y[i]))
              << where << " y " << i;
        for (size_t i = 0; i < ref.dx.size(); ++i)
          ASSERT_TRUE(same_bits(g.grad(xv)[static_cast<int64_t>(i)], ref.dx[i]))
              << where << " dx " << i;
        ++checked;
      }
  EXPECT_GT(checked, 1000);
}

}  // namespace
}  // namespace laof::nn
