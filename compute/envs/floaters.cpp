#include "envs/floaters.h"

#include <cmath>

namespace laof::envs {

void Floaters::reset(int n, double speed, const std::vector<Rgb>& colors, nn::CounterRng& rng) {
  blobs_.clear();
  for (int i = 0; i < n; ++i) {
    Blob b;
    b.r = 2.5 + 2.5 * rng.uniform();
    b.x = b.r + (64 - 2 * b.r) * rng.uniform();
    b.y = b.r + (64 - 2 * b.r) * rng.uniform();
    const double a = 6.283185307179586 * rng.uniform();
    const double v = (0.3 + 0.7 * rng.uniform()) * speed;
    b.vx = v * std::cos(a);
    b.vy = v * std::sin(a);
    b.shape = static_cast<int>(rng.uniform_index(3));
    b.color = colors[rng.uniform_index(colors.size())];
    blobs_.push_back(b);
  }
}

void Floaters::step(nn::CounterRng& rng) {
  for (Blob& b : blobs_) {
    if (rng.uniform() < 0.03) {  // turn by up to +-45 degrees
      const double a = (rng.uniform() - 0.5) * 1.5707963267948966;
      const double c = std::cos(a), s = std::sin(a);
      const double vx = c * b.vx - s * b.vy, vy = s * b.vx + c * b.vy;
      b.vx = vx;
      b.vy = vy;
    }
    b.x += b.vx;
    b.y += b.vy;
    if (b.x < b.r) b.x = 2 * b.r - b.x, b.vx = std::fabs(b.vx);
    if (b.x > 64 - b.r) b.x = 2 * (64 - b.r) - b.x, b.vx = -std::fabs(b.vx);
    if (b.y < b.r) b.y = 2 * b.r - b.y, b.vy = std::fabs(b.vy);
    if (b.y > 64 - b.r) b.y = 2 * (64 - b.r) - b.y, b.vy = -std::fabs(b.vy);
  }
}

void Floaters::draw(Scene& s, uint32_t key_base) const {
  for (size_t i = 0; i < blobs_.size(); ++i) {
    const Blob& b = blobs_[i];
    s.begin(key_base + static_cast<uint32_t>(i), b.x, b.y);
    const auto r = static_cast<float>(b.r);
    if (b.shape == 0)
      s.circle(0, 0, r, b.color);
    else if (b.shape == 1)
      s.rect(-0.85f * r, -0.85f * r, 0.85f * r, 0.85f * r, b.color);
    else
      s.poly({0, -r, 0.9f * r, 0.7f * r, -0.9f * r, 0.7f * r}, b.color);
  }
}

}  // namespace laof::envs
