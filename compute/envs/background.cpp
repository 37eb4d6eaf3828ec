#include "envs/background.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace laof::envs {
namespace {

// Fills a tile with a + (b - a) * w(x, y), w in [0, 1].
template <class W>
cv::Mat fill(int R, Rgb a, Rgb b, W&& w) {
  cv::Mat t(R, R, CV_8UC3);
  for (int y = 0; y < R; ++y) {
    auto* row = t.ptr<uint8_t>(y);
    for (int x = 0; x < R; ++x) {
      const double u = std::clamp(w(x, y), 0.0, 1.0);
      row[3 * x] = static_cast<uint8_t>(std::lround(a.r + (b.r - a.r) * u));
      row[3 * x + 1] = static_cast<uint8_t>(std::lround(a.g + (b.g - a.g) * u));
      row[3 * x + 2] = static_cast<uint8_t>(std::lround(a.b + (b.b - a.b) * u));
    }
  }
  return t;
}

double phase(nn::CounterRng& rng) {
  return kTwoPi * rng.uniform();
}

}  // namespace

cv::Mat tile_waves(int R, Rgb a, Rgb b, int bands, nn::CounterRng& rng) {
  const double p0 = phase(rng), p1 = phase(rng);
  const double s = kTwoPi / R;
  return fill(R, a, b, [&](int x, int y) {
    const double bend = 0.35 * std::sin(2 * s * x + p0);
    const double v = std::sin(bands * s * y + kTwoPi * bend + p1);
    return v > 0.55 ? 1.0 : (v > 0.2 ? 0.45 : 0.0);
  });
}

cv::Mat tile_checker(int R, Rgb a, Rgb b, int cells, nn::CounterRng& rng) {
  const double p0 = phase(rng), p1 = phase(rng);
  const double s = kTwoPi / R;
  return fill(R, a, b, [&](int x, int y) {
    const int cx = x * cells / R, cy = y * cells / R;
    const double n = 0.12 * std::sin(3 * s * x + p0) * std::sin(5 * s * y + p1);
    return ((cx + cy) % 2 ? 0.85 : 0.15) + n;
  });
}

cv::Mat tile_noise(int R, Rgb a, Rgb b, nn::CounterRng& rng) {
  struct Wave {
    int fx, fy;
    double p, amp;
  };
  Wave w[6];
  for (auto& v : w) {
    v.fx = 1 + static_cast<int>(rng.uniform_index(5));
    v.fy = static_cast<int>(rng.uniform_index(5)) - 2;
    v.p = phase(rng);
    v.amp = 0.5 + rng.uniform();
  }
  const double s = kTwoPi / R;
  return fill(R, a, b, [&](int x, int y) {
    double v = 0, tot = 0;
    for (const auto& q : w) {
      v += q.amp * std::sin(s * (q.fx * x + q.fy * y) + q.p);
      tot += q.amp;
    }
    return 0.5 + 0.5 * v / tot * 1.6;
  });
}

cv::Mat tile_stripes(int R, Rgb a, Rgb b, int n, nn::CounterRng& rng) {
  const double p0 = phase(rng);
  const double s = kTwoPi / R;
  return fill(R, a, b,
              [&](int x, int y) { return std::sin(n * s * (x + y) + p0) > 0.3 ? 1.0 : 0.0; });
}

void add_dots(cv::Mat& tile, Rgb dot, int count, double r_units, nn::CounterRng& rng) {
  const int R = tile.rows;
  const int r = std::max(1, static_cast<int>(std::lround(r_units * R / 64.0)));
  for (int i = 0; i < count; ++i) {
    const int cx = static_cast<int>(rng.uniform_index(static_cast<uint64_t>(R)));
    const int cy = static_cast<int>(rng.uniform_index(static_cast<uint64_t>(R)));
    for (int oy = -1; oy <= 1; ++oy)
      for (int ox = -1; ox <= 1; ++ox)
        cv::circle(tile, cv::Point(cx + ox * R, cy + oy * R), r, cv::Scalar(dot.r, dot.g, dot.b),
                   cv::FILLED, cv::LINE_8);
  }
}

}  // namespace laof::envs
