#include "flow/flow_rgb.h"

#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace laof::flow {

namespace {

// floor(180 * (atan2(v, u) + pi) / (2 pi)) exactly as written, in double.
int hue8_reference(double u, double v) {
  const double pi = std::numbers::pi;
  const double hue = (std::atan2(v, u) + pi) / (2.0 * pi);
  const int h8 = static_cast<int>(std::floor(180.0 * hue));
  return h8 >= 180 ? 0 : h8;  // hue == 1 (atan2 == +pi): same direction as hue 0
}

// The same value, fast: atan2 from an octant reduction and an odd Taylor polynomial of
// atan on |t| <= tan(pi/8) (terms up to t^15, error < 2e-8 rad), then the sector
// x = 180 * hue. When x is within 1e-4 sectors of an integer (the approximation error is
// below 1e-6 sectors), the sector is decided by hue8_reference instead, so the result is
// always exactly hue8_reference's.
int hue8_fast(double u, double v) {
  const double pi = std::numbers::pi;
  const double ax = std::fabs(u), ay = std::fabs(v);
  const double mx = std::max(ax, ay), mn = std::min(ax, ay);
  if (mx == 0.0) return hue8_reference(u, v);
  double t = mn / mx, base = 0.0;  // t in [0, 1]
  constexpr double kTanPi8 = 0.41421356237309503;
  if (t > kTanPi8) {
    t = (t - 1.0) / (t + 1.0);  // atan(t) = pi/4 + atan((t - 1) / (t + 1))
    base = pi / 4;
  }
  const double t2 = t * t;
  const double p =
      t *
      (1.0 +
       t2 * (-1.0 / 3 +
             t2 * (1.0 / 5 +
                   t2 * (-1.0 / 7 +
                         t2 * (1.0 / 9 + t2 * (-1.0 / 11 + t2 * (1.0 / 13 + t2 * (-1.0 / 15))))))));
  double a = base + p;          // atan(mn / mx) in [0, pi/4]
  if (ay > ax) a = pi / 2 - a;  // angle of (ax, ay) in [0, pi/2]
  if (u < 0) a = pi - a;        // [0, pi]
  if (v < 0) a = -a;            // [-pi, pi]
  const double x = 90.0 * (a / pi + 1.0);
  const double fl = std::floor(x), frac = x - fl;
  if (frac < 1e-4 || frac > 1.0 - 1e-4) return hue8_reference(u, v);
  const int h8 = static_cast<int>(fl);
  return h8 >= 180 ? 0 : h8;
}

}  // namespace

Hsv8 flow_hsv8_fast(double u, double v, double sigma, int H, int W) {
  if (!(std::isfinite(u) && std::isfinite(v))) return {};
  const double m = std::sqrt(u * u + v * v);
  const double diag = std::sqrt(static_cast<double>(H) * H + static_cast<double>(W) * W);
  const double full = sigma * diag;
  const double m_norm = std::min(1.0, m / full);
  const auto sv = static_cast<uint8_t>(std::floor(255.0 * m_norm));
  return {static_cast<uint8_t>(hue8_fast(u, v)), sv, sv};
}

Hsv8 flow_hsv8(double u, double v, double sigma, int H, int W) {
  if (!(std::isfinite(u) && std::isfinite(v))) return {};
  const double m = std::sqrt(u * u + v * v);
  const double diag = std::sqrt(static_cast<double>(H) * H + static_cast<double>(W) * W);
  const double m_norm = std::min(1.0, m / (sigma * diag));
  const auto sv = static_cast<uint8_t>(std::floor(255.0 * m_norm));
  return {static_cast<uint8_t>(hue8_reference(u, v)), sv, sv};
}

namespace {
struct HsvTable {
  std::vector<cv::Vec3b> rgb;  // [h8 * 256 + v8]
  HsvTable() {
    cv::Mat hsv(180, 256, CV_8UC3), out;
    for (int h = 0; h < 180; ++h)
      for (int v = 0; v < 256; ++v) hsv.at<cv::Vec3b>(h, v) = cv::Vec3b(h, v, v);
    cv::cvtColor(hsv, out, cv::COLOR_HSV2RGB);
    rgb.assign(out.begin<cv::Vec3b>(), out.end<cv::Vec3b>());
  }
};
const HsvTable& table() {
  static const HsvTable t;
  return t;
}
}  // namespace

cv::Vec3b hsv8_to_rgb(uint8_t h8, uint8_t v8) {
  if (h8 >= 180) throw std::invalid_argument("hsv8_to_rgb: h8 must be < 180");
  return table().rgb[static_cast<size_t>(h8) * 256 + v8];
}

namespace {

// One row of flow_to_rgb in two passes: a branch-free pass the compiler vectorises (the fast
// hue sector, the magnitude level, and a flag where the fast sector is not certain), then a
// scalar pass that fixes the flagged pixels with the reference formula and looks up the RGB.
void colour_row(const cv::Vec2f* f, cv::Vec3b* o, int W, double full,
                const std::vector<cv::Vec3b>& lut, std::vector<int>& h8, std::vector<int>& sv,
                std::vector<int>& unsure) {
  constexpr double pi = std::numbers::pi, kTanPi8 = 0.41421356237309503;
  int* hp = h8.data();
  int* sp = sv.data();
  int* up = unsure.data();
  for (int x = 0; x < W; ++x) {
    const double u = f[x][0], v = f[x][1];
    const double ax = std::fabs(u), ay = std::fabs(v);
    const double mx = std::max(ax, ay), mn = std::min(ax, ay);
    const bool zero = !(mx > 0.0);  // also NaN
    const double t0 = mn / (zero ? 1.0 : mx);
    const bool big = t0 > kTanPi8;
    const double tb = (t0 - 1.0) / (t0 + 1.0);  // unconditional: keeps the loop branch-free
    const double t = big ? tb : t0;
    const double t2 = t * t;
    const double p =
        t * (1.0 + t2 * (-1.0 / 3 +
                         t2 * (1.0 / 5 +
                               t2 * (-1.0 / 7 +
                                     t2 * (1.0 / 9 + t2 * (-1.0 / 11 +
                                                           t2 * (1.0 / 13 + t2 * (-1.0 / 15))))))));
    double a = (big ? pi / 4 : 0.0) + p;
    a = ay > ax ? pi / 2 - a : a;
    a = u < 0 ? pi - a : a;
    a = v < 0 ? -a : a;
    const double xs = 90.0 * (a / pi + 1.0);
    const double fl = std::floor(xs), frac = xs - fl;
    const double m = std::sqrt(u * u + v * v);
    const double m_norm = std::min(1.0, m / full);
    const double level = std::floor(255.0 * m_norm);
    const bool finite = std::fabs(u) <= 1e300 && std::fabs(v) <= 1e300;
    hp[x] = static_cast<int>(fl);
    sp[x] = finite ? static_cast<int>(level) : 0;
    up[x] = (zero || frac < 1e-4 || frac > 1.0 - 1e-4) ? 1 : 0;
  }
  for (int x = 0; x < W; ++x) {
    if (sp[x] == 0) {
      o[x] = cv::Vec3b(0, 0, 0);  // V = 0: black whatever the hue
      continue;
    }
    int h = up[x] ? hue8_reference(f[x][0], f[x][1]) : hp[x];
    if (h >= 180) h = 0;
    o[x] = lut[static_cast<size_t>(h) * 256 + static_cast<size_t>(sp[x])];
  }
}

}  // namespace

cv::Mat flow_to_rgb(const cv::Mat& flow, double sigma) {
  if (flow.type() != CV_32FC2)
    throw std::invalid_argument("flow_to_rgb: flow must be CV_32FC2 (u, v), got type " +
                                std::to_string(flow.type()));
  if (!(sigma > 0.0)) throw std::invalid_argument("flow_to_rgb: sigma must be > 0");
  const int H = flow.rows, W = flow.cols;
  const std::vector<cv::Vec3b>& lut = table().rgb;
  const double diag = std::sqrt(static_cast<double>(H) * H + static_cast<double>(W) * W);
  const double full = sigma * diag;  // the same expression as flow_hsv8's
  cv::Mat rgb(H, W, CV_8UC3);
  std::vector<int> h8(static_cast<size_t>(W)), sv(static_cast<size_t>(W)),
      unsure(static_cast<size_t>(W));
  for (int y = 0; y < H; ++y)
    colour_row(flow.ptr<cv::Vec2f>(y), rgb.ptr<cv::Vec3b>(y), W, full, lut, h8, sv, unsure);
  return rgb;
}

cv::Mat resize_rgb_bicubic(const cv::Mat& rgb, cv::Size stored) {
  if (rgb.size() == stored) return rgb;
  cv::Mat out;
  cv::resize(rgb, out, stored, 0, 0, cv::INTER_CUBIC);
  return out;
}

cv::Mat flow_to_rgb_stored(const cv::Mat& flow, double sigma, cv::Size stored) {
  return resize_rgb_bicubic(flow_to_rgb(flow, sigma), stored);
}

double paper_sigma(const std::string& task) {
  if (task == "bigfish" || task == "fish") return 0.01;
  if (task == "chaser" || task == "chase") return 0.02;
  if (task == "heist") return 0.01;
  if (task == "leaper" || task == "leap") return 0.008;
  if (task == "libero" || task == "reach") return 0.05;
  throw std::invalid_argument("paper_sigma: no sigma known for task '" + task +
                              "' (bigfish|fish, chaser|chase, heist, leaper|leap, libero|reach)");
}

}  // namespace laof::flow
