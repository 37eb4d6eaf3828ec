// Flow to RGB: exact colours of hand-made flows (reference-facts.md, "Flow to RGB").
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "flow/flow_rgb.h"
#include "nn/rng.h"

namespace laof::flow {
namespace {

// The RGB OpenCV gives for an 8-bit HSV colour inside a 64 x 64 image of that colour.
cv::Vec3b hsv2rgb(int h, int s, int v) {
  cv::Mat hsv(64, 64, CV_8UC3, cv::Scalar(h, s, v)), rgb;
  cv::cvtColor(hsv, rgb, cv::COLOR_HSV2RGB);
  return rgb.at<cv::Vec3b>(5, 7);
}

cv::Mat constant_flow(int H, int W, float u, float v) {
  return cv::Mat(H, W, CV_32FC2, cv::Scalar(u, v));
}

TEST(FlowRgb, ZeroMotionIsBlack) {
  const cv::Mat rgb = flow_to_rgb(constant_flow(8, 8, 0.f, 0.f), 0.01);
  ASSERT_EQ(rgb.type(), CV_8UC3);
  EXPECT_EQ(cv::countNonZero(rgb.reshape(1)), 0);
  EXPECT_EQ(flow_hsv8(0, 0, 0.01, 8, 8), (Hsv8{90, 0, 0}));
}

TEST(FlowRgb, EachDirectionHasItsHue) {
  // 64 x 64, sigma 0.01: full saturation from m = 0.01 * sqrt(2) * 64 = 0.905 px; use m = 2.
  struct Case {
    float u, v;
    int h8;
  };
  const Case cases[] = {
      {-2, 0, 0},   // left: atan2(+0, -2) = +pi -> hue 1 -> 180 -> mapped to 0: red
      {2, 0, 90},   // right: hue 0.5 -> cyan
      {0, -2, 45},  // up (y down): hue 0.25 -> 90 degrees, yellow-green
      {0, 2, 135},  // down: hue 0.75 -> 270 degrees, violet
  };
  for (const Case& c : cases) {
    const Hsv8 hsv = flow_hsv8(c.u, c.v, 0.01, 64, 64);
    EXPECT_EQ(hsv, (Hsv8{static_cast<uint8_t>(c.h8), 255, 255})) << c.u << "," << c.v;
    const cv::Mat rgb = flow_to_rgb(constant_flow(64, 64, c.u, c.v), 0.01);
    EXPECT_EQ(rgb.at<cv::Vec3b>(5, 7), hsv2rgb(c.h8, 255, 255)) << c.u << "," << c.v;
  }
  EXPECT_EQ(flow_to_rgb(constant_flow(64, 64, -2, 0), 0.01).at<cv::Vec3b>(0, 0),
            cv::Vec3b(255, 0, 0));
}

TEST(FlowRgb, TableEqualsCvtColorOnFullWidthImages) {
  // Every (h8, v8) pair, laid out in images 64 and 512 pixels wide, through cv::cvtColor.
  for (int width : {64, 512}) {
    const int n = 180 * 256;
    cv::Mat hsv(n / width, width, CV_8UC3), rgb;
    for (int i = 0; i < n; ++i)
      hsv.at<cv::Vec3b>(i / width, i % width) = cv::Vec3b(i / 256, i % 256, i % 256);
    cv::cvtColor(hsv, rgb, cv::COLOR_HSV2RGB);
    for (int i = 0; i < n; ++i)
      ASSERT_EQ(rgb.at<cv::Vec3b>(i / width, i % width),
                hsv8_to_rgb(static_cast<uint8_t>(i / 256), static_cast<uint8_t>(i % 256)))
          << "h8 " << i / 256 << " v8 " << i % 256 << " width " << width;
  }
}

// flow_to_rgb's float pass hands the pixels whose hue sector or magnitude level it cannot be
// sure of to the reference: magnitudes on and next to every level boundary, non-finite and
// extreme vectors, and rows of every width up to 17 (the 4-byte stores at a row's end).
TEST(FlowRgb, FloatPathEqualsTheReferenceAtLevelBoundaries) {
  const double inf = std::numeric_limits<double>::infinity(), nan = std::nan("");
  for (double sigma : {0.01, 0.05, 1e-6}) {
    std::vector<std::pair<double, double>> vs;
    const double full = sigma * std::sqrt(2.0) * 48;  // the image below is 48 x 48
    for (int level = 0; level <= 256; ++level)
      for (double rel : {0.0, 1e-7, -1e-7, 1e-6, -1e-6, 1e-4, -1e-4, 3e-3, -3e-3})
        for (double ang : {0.3, 1.9, -2.4}) {
          const double m = level * full / 255.0 * (1.0 + rel);
          vs.emplace_back(m * std::cos(ang), m * std::sin(ang));
        }
    for (double w : {0.5, -0.5, 3.0, -3.0, 1e3, -1e3})  // on the axes, with signed zeros
      for (double z : {0.0, -0.0}) {
        vs.emplace_back(w, z);
        vs.emplace_back(z, w);
      }
    for (double w : {inf, -inf, nan, 1e20, -1e20, 1e-20, 1e-40, 3e38, 0.0, -0.0})
      for (double z : {0.0, 1.0, -0.5}) {
        vs.emplace_back(w, z);
        vs.emplace_back(z, w);
      }
    vs.resize(48 * 48, {0.25, -0.75});
    cv::Mat f(48, 48, CV_32FC2);
    for (size_t i = 0; i < vs.size(); ++i)
      f.at<cv::Vec2f>(static_cast<int>(i / 48), static_cast<int>(i % 48)) =
          cv::Vec2f(static_cast<float>(vs[i].first), static_cast<float>(vs[i].second));
    const cv::Mat rgb = flow_to_rgb(f, sigma);
    for (int y = 0; y < 48; ++y)
      for (int x = 0; x < 48; ++x) {
        const cv::Vec2f g = f.at<cv::Vec2f>(y, x);
        const Hsv8 c = flow_hsv8(g[0], g[1], sigma, 48, 48);
        ASSERT_EQ(rgb.at<cv::Vec3b>(y, x), hsv8_to_rgb(c.h, c.v))
            << g[0] << "," << g[1] << " sigma " << sigma;
      }
    for (int w = 1; w <= 17; ++w) {  // narrow rows: each pixel as in the wide image
      const cv::Mat part = f(cv::Rect(0, 0, w, 48)).clone();
      const cv::Mat got = flow_to_rgb(part, sigma);
      for (int y = 0; y < 48; ++y)
        for (int x = 0; x < w; ++x) {
          const cv::Vec2f g = part.at<cv::Vec2f>(y, x);
          const Hsv8 c = flow_hsv8(g[0], g[1], sigma, 48, w);
          ASSERT_EQ(got.at<cv::Vec3b>(y, x), hsv8_to_rgb(c.h, c.v)) << "width " << w;
        }
    }
  }
}

TEST(FlowRgb, FastPathEqualsTheReferenceFormula) {
  nn::CounterRng rng(42, {1});
  std::vector<std::pair<double, double>> vs;
  for (int i = 0; i < 400000; ++i) {
    const double scale = std::pow(10.0, 6.0 * rng.uniform() - 3.0);  // 1e-3 .. 1e3 px
    vs.emplace_back(scale * (2.0 * rng.uniform() - 1.0), scale * (2.0 * rng.uniform() - 1.0));
  }
  // exactly on and next to every sector boundary, the axes and signed zeros
  for (int k = 0; k <= 180; ++k) {
    const double a = (k / 90.0 - 1.0) * std::numbers::pi;
    for (double d : {0.0, 1e-12, -1e-12, 1e-7, -1e-7})
      for (double r : {0.01, 1.0, 37.5}) vs.emplace_back(r * std::cos(a + d), r * std::sin(a + d));
  }
  for (double z : {0.0, -0.0})
    for (double w : {1.0, -1.0, 0.0, -0.0, 1e-300}) {
      vs.emplace_back(z, w);
      vs.emplace_back(w, z);
    }
  int64_t checked = 0;
  for (const auto& [u, v] : vs) {
    for (double sigma : {0.01, 0.05}) {
      ASSERT_EQ(flow_hsv8_fast(u, v, sigma, 256, 256), flow_hsv8(u, v, sigma, 256, 256))
          << u << "," << v;
      ++checked;
    }
  }
  EXPECT_GT(checked, 800000);
  // flow_to_rgb's vectorised rows on the same vectors
  const int cols = 512, rows = static_cast<int>((vs.size() + cols - 1) / cols);
  cv::Mat all(rows, cols, CV_32FC2, cv::Scalar(0, 0));
  for (size_t i = 0; i < vs.size(); ++i)
    all.at<cv::Vec2f>(static_cast<int>(i) / cols, static_cast<int>(i) % cols) =
        cv::Vec2f(static_cast<float>(vs[i].first), static_cast<float>(vs[i].second));
  for (double sigma : {1e-6, 0.3}) {  // nearly all saturated (every hue is seen); graded
    const cv::Mat all_rgb = flow_to_rgb(all, sigma);
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < cols; ++x) {
        const cv::Vec2f g = all.at<cv::Vec2f>(y, x);
        const Hsv8 c = flow_hsv8(g[0], g[1], sigma, rows, cols);
        ASSERT_EQ(all_rgb.at<cv::Vec3b>(y, x), hsv8_to_rgb(c.h, c.v)) << g[0] << "," << g[1];
      }
  }
  // flow_to_rgb == the table at the reference HSV, pixel by pixel
  cv::Mat f(64, 128, CV_32FC2);
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x)
      f.at<cv::Vec2f>(y, x) =
          cv::Vec2f(4.f * (2.f * rng.uniform() - 1.f), 4.f * (2.f * rng.uniform() - 1.f));
  const cv::Mat rgb = flow_to_rgb(f, 0.02);
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x) {
      const cv::Vec2f g = f.at<cv::Vec2f>(y, x);
      const Hsv8 c = flow_hsv8(g[0], g[1], 0.02, 64, 128);
      ASSERT_EQ(rgb.at<cv::Vec3b>(y, x), hsv8_to_rgb(c.h, c.v)) << x << "," << y;
    }
}

TEST(FlowRgb, HueOneMapsToZeroAndMinusPiAgrees) {
  EXPECT_EQ(flow_hsv8(-1.0, 0.0, 0.05, 10, 10).h, 0);   // atan2(+0, -1) = +pi
  EXPECT_EQ(flow_hsv8(-1.0, -0.0, 0.05, 10, 10).h, 0);  // atan2(-0, -1) = -pi
  // just below +pi and just above -pi
  EXPECT_EQ(flow_hsv8(-1.0, 1e-9, 0.05, 10, 10).h, 179);
  EXPECT_EQ(flow_hsv8(-1.0, -1e-9, 0.05, 10, 10).h, 0);
}

TEST(FlowRgb, SaturationAtSigma) {
  const int H = 48, W = 64;                        // diagonal 80
  const double sigma = 0.05, full = sigma * 80.0;  // m_norm = 1 at 4 px
  EXPECT_EQ(flow_hsv8(full, 0, sigma, H, W).s, 255);
  EXPECT_EQ(flow_hsv8(3 * full, 0, sigma, H, W).v, 255);  // clipped
  EXPECT_EQ(flow_hsv8(full / 2, 0, sigma, H, W).s, 127);  // floor(127.5)
  EXPECT_EQ(flow_hsv8(full / 2, 0, sigma, H, W).v, 127);
  EXPECT_EQ(flow_hsv8(full * 0.999, 0, sigma, H, W).s, 254);
  EXPECT_EQ(flow_hsv8(0, full / 4, sigma, H, W), (Hsv8{135, 63, 63}));
  // a diagonal vector: hue (atan2(1,1) + pi) / 2pi = 0.625 -> floor(112.5) = 112
  const double d = full / std::sqrt(2.0);
  EXPECT_EQ(flow_hsv8(d, d, sigma, H, W), (Hsv8{112, 254, 254}));  // m = full*(1-eps)
}

TEST(FlowRgb, ScaleInvariantNormalisation) {
  // The same motion at 4x the resolution has 4x the magnitude and the same colour.
  for (double u : {0.3, 1.0, -2.5})
    EXPECT_EQ(flow_hsv8(u, 0.7, 0.01, 64, 64), flow_hsv8(4 * u, 4 * 0.7, 0.01, 256, 256));
}

TEST(FlowRgb, BicubicResizeToStored) {
  const cv::Mat f = constant_flow(256, 256, 5.f, 0.f);
  const cv::Mat big = flow_to_rgb(f, 0.01);
  const cv::Mat small = flow_to_rgb_stored(f, 0.01, cv::Size(64, 64));
  ASSERT_EQ(small.size(), cv::Size(64, 64));
  cv::Mat expect;
  cv::resize(big, expect, cv::Size(64, 64), 0, 0, cv::INTER_CUBIC);
  EXPECT_EQ(cv::norm(small, expect, cv::NORM_INF), 0.0);
  EXPECT_EQ(small.at<cv::Vec3b>(30, 30), hsv2rgb(90, 255, 255));  // uniform flow stays exact
}

TEST(FlowRgb, RejectsBadInput) {
  EXPECT_THROW(flow_to_rgb(cv::Mat(4, 4, CV_32FC1), 0.01), std::invalid_argument);
  EXPECT_THROW(flow_to_rgb(constant_flow(4, 4, 1, 1), 0.0), std::invalid_argument);
  EXPECT_EQ(flow_hsv8(NAN, 1.0, 0.01, 4, 4), Hsv8{});
}

TEST(FlowRgb, PaperSigmas) {
  EXPECT_EQ(paper_sigma("bigfish"), 0.01);
  EXPECT_EQ(paper_sigma("chase"), 0.02);
  EXPECT_EQ(paper_sigma("leaper"), 0.008);
  EXPECT_EQ(paper_sigma("reach"), 0.05);
  EXPECT_THROW(paper_sigma("pong"), std::invalid_argument);
}

}  // namespace
}  // namespace laof::flow
