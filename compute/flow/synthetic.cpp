#include "flow/synthetic.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "nn/rng.h"

namespace laof::flow {
namespace {

// Low-saturation earthy texture at the render size, blurred in proportion to the scale so it
// looks the same at every scale.
cv::Mat background(int n, int scale, uint64_t seed) {
  nn::CounterRng rng(seed, {0x6267u});  // "bg"
  cv::Mat noise(n, n, CV_32FC1);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) noise.at<float>(y, x) = rng.uniform();
  cv::Mat smooth;
  cv::GaussianBlur(noise, smooth, cv::Size(0, 0), 1.2 * scale);
  cv::normalize(smooth, smooth, 0.0, 1.0, cv::NORM_MINMAX);
  cv::Mat img(n, n, CV_8UC3);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const float s = smooth.at<float>(y, x);
      // grey-brown: R > G > B with saturation well below the colour boxes' S >= 60
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uint8_t>(60 + 150 * s),
                                          cv::saturate_cast<uint8_t>(55 + 140 * s),
                                          cv::saturate_cast<uint8_t>(50 + 120 * s));
    }
  return img;
}

// A textured square at stored position p (side w stored px) drawn at the render scale. The
// texture is fixed to the sprite (it moves with it): a smooth brightness map in [0.45, 1]
// (per-stored-pixel noise from the counter-based RNG, Gaussian-blurred with sigma 1 stored px,
// upsampled bilinearly to the render scale) times `colour`, inside a darker one-pixel rim.
// Smooth, because white-noise texture moving by more than its correlation length defeats the
// coarse-to-fine variational estimators (TV-L1, Farneback) in a way real sprites do not.
void draw_sprite(cv::Mat& img, cv::Point p, int w, int scale, cv::Vec3b colour, uint64_t seed) {
  nn::CounterRng rng(seed, {0x737072u});  // "spr"
  cv::Mat shade(w, w, CV_32FC1);
  for (int y = 0; y < w; ++y)
    for (int x = 0; x < w; ++x) shade.at<float>(y, x) = rng.uniform();
  cv::GaussianBlur(shade, shade, cv::Size(0, 0), 1.0);
  cv::normalize(shade, shade, 0.45, 1.0, cv::NORM_MINMAX);
  if (scale > 1) cv::resize(shade, shade, cv::Size(w * scale, w * scale), 0, 0, cv::INTER_LINEAR);
  for (int y = 0; y < w * scale; ++y)
    for (int x = 0; x < w * scale; ++x) {
      const int sx = x / scale, sy = y / scale;
      const bool rim = sx == 0 || sy == 0 || sx == w - 1 || sy == w - 1;
      const float s = rim ? 0.4f : shade.at<float>(y, x);
      cv::Vec3b c;
      for (int ch = 0; ch < 3; ++ch) c[ch] = cv::saturate_cast<uint8_t>(s * colour[ch]);
      img.at<cv::Vec3b>(p.y * scale + y, p.x * scale + x) = c;
    }
}

std::vector<cv::Point> path(cv::Point start, cv::Point vel, int w, int size, int T) {
  std::vector<cv::Point> ps{start};
  for (int t = 1; t < T; ++t) {
    cv::Point p = ps.back() + vel;
    if (p.x < 0 || p.x > size - w) {
      vel.x = -vel.x;
      p.x = ps.back().x + vel.x;
    }
    if (p.y < 0 || p.y > size - w) {
      vel.y = -vel.y;
      p.y = ps.back().y + vel.y;
    }
    p.x = std::clamp(p.x, 0, size - w);
    p.y = std::clamp(p.y, 0, size - w);
    ps.push_back(p);
  }
  return ps;
}

}  // namespace

data::Trajectory make_synthetic_trajectory(const SyntheticOptions& opt,
                                           std::vector<cv::Mat>* render) {
  if (opt.size < 16 || opt.scale < 1 || opt.T < 2 || opt.sprite < 4 || opt.sprite > opt.size / 2)
    throw std::invalid_argument("make_synthetic_trajectory: bad options");
  const int n = opt.size, k = opt.scale, w = opt.sprite, dw = std::max(4, w * 3 / 4);
  nn::CounterRng rng(opt.seed, {0x706f73u});  // "pos"
  cv::Point a0(static_cast<int>(rng.uniform_index(static_cast<uint64_t>(n - w + 1))),
               static_cast<int>(rng.uniform_index(static_cast<uint64_t>(n - w + 1))));
  if (opt.start.x >= 0 && opt.start.y >= 0)
    a0 = cv::Point(std::min(opt.start.x, n - w), std::min(opt.start.y, n - w));
  const cv::Point d0(static_cast<int>(rng.uniform_index(static_cast<uint64_t>(n - dw + 1))),
                     static_cast<int>(rng.uniform_index(static_cast<uint64_t>(n - dw + 1))));
  const auto pa = path(a0, opt.velocity, w, n, opt.T);
  const auto pd = path(d0, opt.distractor_velocity, dw, n, opt.T);
  const cv::Mat bg = background(n * k, k, opt.seed);

  data::Trajectory tr;
  tr.T = opt.T;
  tr.H = tr.W = n;
  const size_t hw = static_cast<size_t>(n) * static_cast<size_t>(n);
  tr.obs.assign(static_cast<size_t>(opt.T) * hw * 3, 0);
  tr.gt_mask.assign(static_cast<size_t>(opt.T) * hw, 0);
  tr.gt_flow.assign(static_cast<size_t>(opt.T) * hw * 2, 0.f);
  tr.ta.assign(static_cast<size_t>(opt.T), 0);
  tr.done.assign(static_cast<size_t>(opt.T), 0);
  tr.done.back() = 1;
  tr.rewards.assign(static_cast<size_t>(opt.T), 0.f);
  tr.ep_returns.assign(static_cast<size_t>(opt.T), 0.f);
  if (render) render->clear();
  for (int t = 0; t < opt.T; ++t) {
    cv::Mat img = bg.clone();
    if (opt.distractor)
      draw_sprite(img, pd[static_cast<size_t>(t)], dw, k, {180, 80, 230}, opt.seed + 1);
    draw_sprite(img, pa[static_cast<size_t>(t)], w, k, {70, 235, 80}, opt.seed);
    cv::Mat stored;
    if (k == 1)
      stored = img;
    else
      cv::resize(img, stored, cv::Size(n, n), 0, 0, cv::INTER_AREA);
    std::copy(stored.data, stored.data + hw * 3, tr.obs.begin() + static_cast<long>(t * hw * 3));
    if (render) render->push_back(img);
    const bool last = t + 1 == opt.T;
    const cv::Point va =
        last ? cv::Point(0, 0) : pa[static_cast<size_t>(t + 1)] - pa[static_cast<size_t>(t)];
    const cv::Point vd =
        last ? cv::Point(0, 0) : pd[static_cast<size_t>(t + 1)] - pd[static_cast<size_t>(t)];
    uint8_t* m = tr.gt_mask.data() + static_cast<size_t>(t) * hw;
    float* f = tr.gt_flow.data() + static_cast<size_t>(t) * hw * 2;
    auto inside = [](cv::Point p, int side, int x, int y) {
      return x >= p.x && x < p.x + side && y >= p.y && y < p.y + side;
    };
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const size_t i = static_cast<size_t>(y) * static_cast<size_t>(n) + static_cast<size_t>(x);
        if (inside(pa[static_cast<size_t>(t)], w, x, y)) {
          m[i] = 1;
          f[2 * i] = static_cast<float>(va.x);
          f[2 * i + 1] = static_cast<float>(va.y);
        } else if (opt.distractor && inside(pd[static_cast<size_t>(t)], dw, x, y)) {
          f[2 * i] = static_cast<float>(vd.x);
          f[2 * i + 1] = static_cast<float>(vd.y);
        }
      }
  }
  return tr;
}

}  // namespace laof::flow
