// conv2d_backward with dx_uninitialised (nn/kernels/conv.h): over a dx full of garbage it must
// give bit for bit the dx of zero-filling and accumulating, on the direct driver's geometries
// (written in place) and on the others (zero-filled first).
#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "nn/kernels/conv.h"

namespace laof::nn::kernels {
namespace {

TEST(ConvDxOverwrite, UninitialisedDxIsBitwiseTheZeroFilledOne) {
  const Conv2dGeom geoms[] = {
      {2, 3, 32, 32, 8, 3, 1, 1},   // direct
      {2, 8, 16, 16, 4, 3, 1, 1},   // direct, rows of 16
      {2, 16, 64, 64, 3, 1, 1, 0},  // direct, 1x1
      {2, 8, 8, 8, 16, 3, 1, 1},    // packed (rows of 8)
      {2, 4, 3, 3, 5, 3, 1, 1},     // Eigen (under 16 pixels)
      {1, 4, 9, 9, 6, 3, 2, 1},     // stride 2
  };
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> d(-1.f, 1.f);
  for (const Conv2dGeom& g : geoms) {
    const size_t nx = static_cast<size_t>(g.n) * g.c_in * g.h * g.w;
    const size_t nw = static_cast<size_t>(g.c_out) * g.c_in * g.k * g.k;
    const size_t ny = static_cast<size_t>(g.n) * g.c_out * g.out_h() * g.out_w();
    std::vector<float> x(nx), w(nw), dy(ny);
    for (float& v : x) v = d(rng);
    for (float& v : w) v = d(rng);
    for (float& v : dy) v = d(rng);
    dy[0] = -0.f;  // a negative zero among the products
    std::vector<float> dx_zero(nx, 0.f), dx_garbage(nx, std::numeric_limits<float>::quiet_NaN());
    std::vector<float> dw_a(nw, 0.f), dw_b(nw, 0.f), db_a(static_cast<size_t>(g.c_out), 0.f),
        db_b(db_a);
    conv2d_backward(g, x.data(), w.data(), dy.data(), dx_zero.data(), dw_a.data(), db_a.data());
    conv2d_backward(g, x.data(), w.data(), dy.data(), dx_garbage.data(), dw_b.data(), db_b.data(),
                    true);
    const std::string where = std::to_string(g.c_in) + "->" + std::to_string(g.c_out) + "@" +
                              std::to_string(g.h) + " k" + std::to_string(g.k) + " s" +
                              std::to_string(g.stride);
    EXPECT_EQ(0, std::memcmp(dx_zero.data(), dx_garbage.data(), nx * sizeof(float))) << where;
    EXPECT_EQ(0, std::memcmp(dw_a.data(), dw_b.data(), nw * sizeof(float))) << where;
    EXPECT_EQ(0, std::memcmp(db_a.data(), db_b.data(), db_a.size() * sizeof(float))) << where;
  }
}

}  // namespace
}  // namespace laof::nn::kernels
