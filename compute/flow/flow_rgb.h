#pragma once
// Optical flow as an RGB image, exactly as the paper's Sec. 4.3 (reference-facts.md).
//
// For a flow field (u, v) computed at resolution H x W (u = dx, v = dy in pixels, y down):
//   hue    = (atan2(v, u) + pi) / (2 pi)                          in [0, 1]
//   m      = sqrt(u^2 + v^2)
//   m_norm = min(1, m / (sigma * sqrt(H^2 + W^2)))
//   8-bit HSV with OpenCV's ranges: H8 = floor(180 * hue), S8 = V8 = floor(255 * m_norm),
//   then cv::cvtColor(COLOR_HSV2RGB). Zero motion is black (S = V = 0).
// Edge case: hue == 1 exactly (atan2 returned +pi, i.e. v == +0 and u < 0) gives H8 = 180,
// outside OpenCV's [0, 180) hue range; it is mapped to 0, the same hue as atan2 = -pi (the
// same direction, pure leftward motion). All arithmetic is in double, so the colour of a
// vector is a pure function of (u, v, sigma, H, W).
//
// Colour wheel under this formula (y down): left -> H8 0 (red), up (v < 0) -> H8 45
// (yellow-green), right -> H8 90 (cyan), down (v > 0) -> H8 135 (violet).
//
// The HSV -> RGB step: since S8 == V8, the RGB is a function of (H8, V8) only, and is read
// from a 180 x 256 table built once with cv::cvtColor(COLOR_HSV2RGB) on rows 256 pixels wide.
// Why a table: OpenCV 4.6's 8-bit HSV2RGB has a vectorised path and a scalar path for the
// tail of a row that differ by 1 in some channels (e.g. H8 90 at full S, V: (0, 254, 255)
// vectorised, (0, 255, 255) scalar), so cvtColor's result would depend on a pixel's column and
// the image width. The table holds the vectorised results (what OpenCV gives on every pixel of
// a 64, 256 or 512 px wide image, the sizes used here and by the authors), so a flow vector's
// colour is a pure function of (u, v, sigma, H, W), wherever the pixel is.
//
// Scale invariance: a flow computed at k times the resolution has k times the magnitudes and a
// k times larger diagonal, so m_norm (and the colour) does not depend on the resolution.
//
// The paper computes flow at the render size (512 px) and stores 64 px images: the RGB flow is
// resized to the stored size with bicubic interpolation (cv::INTER_CUBIC, saturating to uint8).
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

namespace laof::flow {

struct Hsv8 {
  uint8_t h = 0, s = 0, v = 0;
  friend bool operator==(const Hsv8&, const Hsv8&) = default;
};

// The 8-bit HSV of one flow vector for a flow computed at H x W. sigma > 0. The reference:
// the formulas above with std::atan2, in double.
Hsv8 flow_hsv8(double u, double v, double sigma, int H, int W);
// The same result by flow_to_rgb's fast path (a polynomial atan2 decides the hue sector
// unless the angle is within 1e-4 sectors of a sector boundary, where std::atan2 decides);
// equal to flow_hsv8 for every input (tests/flow/test_flow_rgb.cpp).
Hsv8 flow_hsv8_fast(double u, double v, double sigma, int H, int W);

// flow: CV_32FC2 (u, v), H x W. Returns CV_8UC3 RGB of the same size. Throws
// std::invalid_argument on a wrong type or sigma <= 0. Non-finite vectors are black.
cv::Mat flow_to_rgb(const cv::Mat& flow, double sigma);

// The RGB of 8-bit HSV (h8, s8 = v8, v8), h8 < 180: the table described above.
cv::Vec3b hsv8_to_rgb(uint8_t h8, uint8_t v8);

// Resizes an RGB (or any CV_8UC3) image to `stored` with bicubic interpolation; returns the
// input (not a copy) when the sizes already match.
cv::Mat resize_rgb_bicubic(const cv::Mat& rgb, cv::Size stored);

// flow_to_rgb at the flow's own (render) size, then resize_rgb_bicubic to `stored`.
cv::Mat flow_to_rgb_stored(const cv::Mat& flow, double sigma, cv::Size stored);

// The paper's sigma per task (Table of task hyper-parameters and the authors' code):
// bigfish 0.01, chaser 0.02 (code; the paper's table says 0.01), heist 0.01, leaper 0.008 (code;
// table: 0.005), libero 0.05; our environments map onto them: fish -> bigfish, chase -> chaser,
// leap -> leaper, heist -> heist, reach -> libero. Throws std::invalid_argument for others.
double paper_sigma(const std::string& task);

}  // namespace laof::flow
