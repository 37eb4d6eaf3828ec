#pragma once
// Helpers shared by the environment tests.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "common/temp_dir.h"

namespace laof::envs::test {

using laof::test::TempDir;  // tests/common/temp_dir.h

// Bilinear sample of an HWC uint8 image at (x, y), channel c; false when outside.
inline bool sample(std::span<const uint8_t> img, int S, double x, double y, int c, double& out) {
  if (x < 0 || y < 0 || x > S - 1 || y > S - 1) return false;
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const int x1 = std::min(x0 + 1, S - 1), y1 = std::min(y0 + 1, S - 1);
  const double fx = x - x0, fy = y - y0;
  auto at = [&](int xx, int yy) {
    return static_cast<double>(img[(static_cast<size_t>(yy) * S + xx) * 3 + c]);
  };
  out = (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x1, y0)) +
        fy * ((1 - fx) * at(x0, y1) + fx * at(x1, y1));
  return true;
}

// Warping statistics of one step on the agent's interior pixels: for every pixel p with
// mask0 = 1 on p and its 4 neighbours, whose flow target p + f lands inside the image on a
// pixel with mask1 = 1, compares o0(p) with bilinear o1(p + f) (and with o1(p), zero flow).
struct WarpStats {
  int64_t pixels = 0;
  double err_flow = 0, err_zero = 0;  // summed max-abs difference over channels
  int64_t exact = 0;                  // pixels with all channels within 8 levels (flow)
  bool moved = false;                 // some checked pixel has |flow| >= 0.5
  // Geometry: of all agent pixels of o_t, how many land (rounded p + f) on an agent pixel of
  // o_t+1, with the flow and with zero flow.
  int64_t agent = 0, land_flow = 0, land_zero = 0;
};

inline WarpStats warp_stats(std::span<const uint8_t> o0, std::span<const uint8_t> m0,
                            std::span<const float> flow, std::span<const uint8_t> o1,
                            std::span<const uint8_t> m1, int S) {
  WarpStats w;
  auto mask = [&](std::span<const uint8_t> m, int x, int y) {
    return x >= 0 && y >= 0 && x < S && y < S && m[static_cast<size_t>(y) * S + x] != 0;
  };
  for (int y = 0; y < S; ++y)
    for (int x = 0; x < S; ++x) {
      if (!mask(m0, x, y)) continue;
      const size_t j = static_cast<size_t>(y) * S + x;
      w.agent++;
      w.land_flow += mask(m1, static_cast<int>(std::lround(x + flow[2 * j])),
                          static_cast<int>(std::lround(y + flow[2 * j + 1])));
      w.land_zero += mask(m1, x, y);
    }
  for (int y = 0; y < S; ++y)
    for (int x = 0; x < S; ++x) {
      if (!mask(m0, x, y) || !mask(m0, x - 1, y) || !mask(m0, x + 1, y) || !mask(m0, x, y - 1) ||
          !mask(m0, x, y + 1))
        continue;
      const size_t i = static_cast<size_t>(y) * S + x;
      const double u = flow[2 * i], v = flow[2 * i + 1];
      const double tx = x + u, ty = y + v;
      if (!mask(m1, static_cast<int>(std::lround(tx)), static_cast<int>(std::lround(ty)))) continue;
      double e = 0, z = 0;
      bool inside = true;
      for (int c = 0; c < 3 && inside; ++c) {
        double s = 0;
        inside = sample(o1, S, tx, ty, c, s);
        e = std::max(e, std::fabs(s - o0[3 * i + static_cast<size_t>(c)]));
        z = std::max(z, std::fabs(static_cast<double>(o1[3 * i + static_cast<size_t>(c)]) -
                                  o0[3 * i + static_cast<size_t>(c)]));
      }
      if (!inside) continue;
      w.pixels++;
      w.err_flow += e;
      w.err_zero += z;
      w.exact += e <= 8;
      w.moved |= std::hypot(u, v) >= 0.5;
    }
  return w;
}

}  // namespace laof::envs::test
