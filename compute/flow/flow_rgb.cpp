#include "flow/flow_rgb.h"

#include <algorithm>
#include <cmath>
#include <cstring>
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

namespace {
// hue8_reference of a vector on an axis (u or v zero, not both): atan2 of such a vector is
// exactly 0, +-pi/2 or +-pi whatever its length (C / IEEE 754), so its hue depends on the signs
// only; the eight cases are computed once with hue8_reference itself.
int hue8_axis(double u, double v) {
  static const int table[8] = {hue8_reference(1.0, 0.0),  hue8_reference(1.0, -0.0),
                               hue8_reference(-1.0, 0.0), hue8_reference(-1.0, -0.0),
                               hue8_reference(0.0, 1.0),  hue8_reference(-0.0, 1.0),
                               hue8_reference(0.0, -1.0), hue8_reference(-0.0, -1.0)};
  if (v == 0.0) return table[(u < 0 ? 2 : 0) + (std::signbit(v) ? 1 : 0)];
  return table[4 + (v < 0 ? 2 : 0) + (std::signbit(u) ? 1 : 0)];
}

// flow_hsv8 with full = sigma * sqrt(H^2 + W^2) computed by the caller (the same expression).
// `axes`: vectors on an axis take their hue from hue8_axis (the same value, no atan2).
Hsv8 hsv8_full(double u, double v, double full, bool axes = false) {
  if (!(std::isfinite(u) && std::isfinite(v))) return {};
  const double m = std::sqrt(u * u + v * v);
  const double m_norm = std::min(1.0, m / full);
  const auto sv = static_cast<uint8_t>(std::floor(255.0 * m_norm));
  const bool on_axis = axes && (u == 0.0) != (v == 0.0);
  return {static_cast<uint8_t>(on_axis ? hue8_axis(u, v) : hue8_reference(u, v)), sv, sv};
}
}  // namespace

Hsv8 flow_hsv8(double u, double v, double sigma, int H, int W) {
  const double diag = std::sqrt(static_cast<double>(H) * H + static_cast<double>(W) * W);
  return hsv8_full(u, v, sigma * diag);
}

namespace {
struct HsvTable {
  std::vector<cv::Vec3b> rgb;  // [h8 * 256 + v8]
  std::vector<uint32_t> rgb0;  // the same as the bytes (R, G, B, 0), for 4-byte stores
  HsvTable() {
    cv::Mat hsv(180, 256, CV_8UC3), out;
    for (int h = 0; h < 180; ++h)
      for (int v = 0; v < 256; ++v) hsv.at<cv::Vec3b>(h, v) = cv::Vec3b(h, v, v);
    cv::cvtColor(hsv, out, cv::COLOR_HSV2RGB);
    rgb.assign(out.begin<cv::Vec3b>(), out.end<cv::Vec3b>());
    for (const cv::Vec3b& c : rgb) {
      const uint8_t b[4] = {c[0], c[1], c[2], 0};
      uint32_t w = 0;
      std::memcpy(&w, b, 4);
      rgb0.push_back(w);
    }
    for (int h = 0; h < 180; ++h)  // V8 = 0 is black for every hue (flow_to_rgb relies on it)
      if (rgb[static_cast<size_t>(h) * 256] != cv::Vec3b(0, 0, 0))
        throw std::logic_error("flow_rgb: OpenCV's HSV2RGB of V = 0 is not black");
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

// One row of flow_to_rgb in two passes: a branch-free pass in float that the compiler
// vectorises (16 pixels per AVX-512 instruction), giving the hue sector and the magnitude
// level with a flag where either is not certain, then a scalar pass that looks up the RGB and
// recomputes the flagged pixels with the reference formula (flow_hsv8, in double).
// Why the float values are exact where not flagged: every float step has a relative error of
// at most 2^-24 (u, v are floats, so the inputs are exact). The angle a comes from at most
// ~12 float operations on values <= pi plus the polynomial's truncation error (< 3e-8 rad), so
// |a - atan2(v, u)| < 2e-6 rad; the sector position xs = a * 90/pi + 90 then errs by less than
// 6e-5 + 2 ulp(180) < 1e-4 sectors. The level 255 * m / full (m = sqrt(u^2 + v^2)) has a
// relative error below 1e-6, i.e. < 3e-4 levels at 255. A pixel is flagged when xs or the level
// lies within 2e-3 of an integer (where floor could differ from the reference's), when u^2 +
// v^2 is outside [1e-30, 1e30] (float under- / overflow) or not finite, but not for (0, 0)
// (its level is exactly 0), nor when the level is below 1 - 2e-3 (then it is 0 and the pixel
// black for any hue).
// Outside the flags both floors equal the exact value's floor, and so the reference's.
void colour_row(const cv::Vec2f* f, uint8_t* o, int W, double full,
                const std::vector<uint32_t>& lut, std::vector<int>& index,
                std::vector<int>& unsure) {
  constexpr float pi = std::numbers::pi_v<float>, kTanPi8 = 0.41421356f, kMargin = 2e-3f;
  const float k = static_cast<float>(255.0 / full);
  int* ip = index.data();
  int* up = unsure.data();
  const float* fp = f[0].val;  // u0 v0 u1 v1 ... (cv::Vec2f is two packed floats)
  for (int x = 0; x < W; ++x) {
    const float u = fp[2 * x], v = fp[2 * x + 1];
    const float ax = std::fabs(u), ay = std::fabs(v);
    const float mx = std::max(ax, ay), mn = std::min(ax, ay);
    const float m2 = u * u + v * v;
    const bool odd = !(m2 >= 1e-30f && m2 <= 1e30f);  // also NaN, infinities and (0, 0)
    const bool zero = (u == 0.0f) & (v == 0.0f);      // exactly: level 0, black
    const float t0 = mn / (odd ? 1.0f : mx);
    const bool big = t0 > kTanPi8;
    const float tb = (t0 - 1.0f) / (t0 + 1.0f);  // unconditional: keeps the loop branch-free
    const float t = big ? tb : t0;
    const float t2 = t * t;
    const float p =
        t * (1.0f +
             t2 * (-1.0f / 3 +
                   t2 * (1.0f / 5 +
                         t2 * (-1.0f / 7 +
                               t2 * (1.0f / 9 +
                                     t2 * (-1.0f / 11 + t2 * (1.0f / 13 + t2 * (-1.0f / 15))))))));
    float a = (big ? pi / 4 : 0.0f) + p;
    a = ay > ax ? pi / 2 - a : a;
    a = u < 0 ? pi - a : a;
    a = v < 0 ? -a : a;
    const float xs = a * (90.0f / pi) + 90.0f;
    const float fl = std::floor(xs), frac = xs - fl;
    const float level = std::min(std::sqrt(odd ? 0.0f : m2) * k, 256.0f);
    const float lfl = std::floor(level), lfrac = level - lfl;
    // Distance of xs and (below saturation) the level to the nearest integer; written as a
    // float expression because GCC 12 does not vectorise the loop with the flags OR-ed as bools.
    // A level below 1 - kMargin is certainly 0 (black, whatever the hue): most pixels of a
    // mostly static scene, so they must not take the slow path.
    const float dist = level < 1.0f - kMargin
                           ? 1.0f
                           : std::min(std::min(frac, 1 - frac),
                                      level < 255.0f + kMargin ? std::min(lfrac, 1 - lfrac) : 1.0f);
    // the table index h8 * 256 + v8, kept inside the table for every input (NaN: 0)
    ip[x] = 256 * static_cast<int>(fl >= 0.0f ? std::min(fl, 179.0f) : 0.0f) +
            static_cast<int>(lfl >= 0.0f ? std::min(lfl, 255.0f) : 0.0f);
    // odd vectors go to the reference, except (0, 0): its level is exactly 0 (black)
    up[x] = (std::max(odd ? 0.0f : 1.0f, zero ? 1.0f : 0.0f) > 0.5f ? dist : 0.0f) < kMargin;
  }
  // The RGB of each pixel as 4 bytes (R, G, B, 0) stored at o + 3x: the next pixel overwrites
  // the fourth byte; the row's last pixel is stored with 3 bytes.
  for (int x = 0; x < W; ++x) {
    uint32_t rgb0;
    if (up[x]) {
      const Hsv8 c = hsv8_full(f[x][0], f[x][1], full, true);
      rgb0 = lut[static_cast<size_t>(c.h >= 180 ? 0 : c.h) * 256 + c.v];
    } else {
      rgb0 = lut[static_cast<size_t>(ip[x])];  // V8 = 0 entries are black
    }
    std::memcpy(o + 3 * static_cast<size_t>(x), &rgb0, x + 1 < W ? 4 : 3);
  }
}

}  // namespace

cv::Mat flow_to_rgb(const cv::Mat& flow, double sigma) {
  if (flow.type() != CV_32FC2)
    throw std::invalid_argument("flow_to_rgb: flow must be CV_32FC2 (u, v), got type " +
                                std::to_string(flow.type()));
  if (!(sigma > 0.0)) throw std::invalid_argument("flow_to_rgb: sigma must be > 0");
  const int H = flow.rows, W = flow.cols;
  const std::vector<uint32_t>& lut = table().rgb0;
  const double diag = std::sqrt(static_cast<double>(H) * H + static_cast<double>(W) * W);
  const double full = sigma * diag;  // the same expression as flow_hsv8's
  cv::Mat rgb(H, W, CV_8UC3);
  std::vector<int> index(static_cast<size_t>(W)), unsure(static_cast<size_t>(W));
  for (int y = 0; y < H; ++y)
    colour_row(flow.ptr<cv::Vec2f>(y), rgb.ptr<uint8_t>(y), W, full, lut, index, unsure);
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
