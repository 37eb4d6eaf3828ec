// AdamW, the learning-rate schedule and clipping against hand-computed values; the fixed
// ranges of the sharded reduction and a range's owner step against the whole-buffer step.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "nn/optim/adamw.h"
#include "nn/optim/clip.h"
#include "nn/optim/range_optimizer.h"
#include "nn/optim/ranges.h"
#include "nn/optim/schedule.h"

namespace laof::nn {
namespace {

TEST(Optim, AdamWTwoStepsByHand) {
  AdamWConfig c{0.9f, 0.999f, 1e-8f, 0.1f};
  AdamW opt(2, c);
  std::vector<float> p{1.f, -2.f};
  std::vector<float> g{0.5f, 0.f};
  const float lr = 0.01f;
  opt.step(p.data(), g.data(), lr);
  // Step 1: p *= (1 - lr*wd); m = 0.05, v = 0.00025; mhat = 0.5, vhat = 0.25 -> update lr*0.5/0.5.
  double p0 = 1.0 * (1 - 0.001) - 0.01 * 0.5 / (0.5 + 1e-8);
  double p1 = -2.0 * (1 - 0.001);  // zero gradient: only decay
  EXPECT_NEAR(p[0], p0, 1e-6);
  EXPECT_NEAR(p[1], p1, 1e-6);
  g = {-1.f, 0.f};
  opt.step(p.data(), g.data(), lr);
  const double m = 0.9 * 0.05 + 0.1 * -1.0, v = 0.999 * 0.00025 + 0.001 * 1.0;
  const double mhat = m / (1 - 0.81), vhat = v / (1 - 0.999 * 0.999);
  p0 = p0 * (1 - 0.001) - 0.01 * mhat / (std::sqrt(vhat) + 1e-8);
  EXPECT_NEAR(p[0], p0, 1e-6);
  EXPECT_NEAR(p[1], p1 * (1 - 0.001), 1e-6);
  EXPECT_EQ(opt.steps(), 2);
}

TEST(Optim, PaperScheduleByHand) {
  LrSchedule s;  // 3e-4, warm-up 50 from 0.1x, linear to 0.01x at 50k
  EXPECT_FLOAT_EQ(s.lr(0), 3e-5f);
  EXPECT_FLOAT_EQ(s.lr(25), 3e-4f * 0.55f);
  EXPECT_FLOAT_EQ(s.lr(50), 3e-4f);
  EXPECT_NEAR(s.lr(50 + 49950 / 2), 3e-4 * (1 - 0.99 / 2), 1e-9);
  EXPECT_FLOAT_EQ(s.lr(50000), 3e-6f);
  EXPECT_FLOAT_EQ(s.lr(90000), 3e-6f);
  LrSchedule distill{2e-4f, 1000, 60000, 0.f, 0.f};
  EXPECT_FLOAT_EQ(distill.lr(0), 0.f);
  EXPECT_FLOAT_EQ(distill.lr(500), 1e-4f);
  EXPECT_FLOAT_EQ(distill.lr(1000), 2e-4f);
  EXPECT_NEAR(distill.lr(30500), 1e-4, 1e-9);
  EXPECT_FLOAT_EQ(distill.lr(60000), 0.f);
}

TEST(Optim, GlobalNormClip) {
  std::vector<float> g{3.f, 4.f};
  EXPECT_FLOAT_EQ(clip_grad_norm(g.data(), 2, 10.f), 5.f);
  EXPECT_EQ(g[0], 3.f);  // below the threshold: untouched
  EXPECT_FLOAT_EQ(clip_grad_norm(g.data(), 2, 1.f), 5.f);
  EXPECT_NEAR(g[0], 0.6f, 1e-6f);
  EXPECT_NEAR(g[1], 0.8f, 1e-6f);
}

}  // namespace
}  // namespace laof::nn

namespace laof::nn {
namespace {

bool same_bits(const float* a, const float* b, size_t n) {
  return std::memcmp(a, b, n * sizeof(float)) == 0;
}

TEST(FlatRanges, MultiplesOfSixteenThatCoverTheBufferInOrder) {
  const auto r = flat_ranges(100, 3);  // ceil(100 / 3) = 34 -> 48
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(r[0].begin, 0);
  EXPECT_EQ(r[0].end, 48);
  EXPECT_EQ(r[1].begin, 48);
  EXPECT_EQ(r[1].end, 96);
  EXPECT_EQ(r[2].begin, 96);
  EXPECT_EQ(r[2].end, 100);
  EXPECT_EQ(flat_ranges(100, 1)[0].end, 100);
  EXPECT_EQ(flat_ranges(7, 1)[0].size(), 7);
  // 100 floats hold at most 7 ranges of 16; 8 would leave the last one empty.
  EXPECT_EQ(flat_ranges(100, 7).back().end, 100);
  try {
    flat_ranges(100, 8);
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("at most 7"), std::string::npos) << e.what();
  }
  EXPECT_THROW(flat_ranges(100, 0), std::invalid_argument);
}

TEST(Optim, ClippingNormFromRangeSumsInRangeOrder) {
  std::vector<float> g(40);
  for (size_t i = 0; i < g.size(); ++i) g[i] = 0.25f * static_cast<float>(i % 7) - 0.5f;
  double all = 0.0;
  for (float x : g) all += static_cast<double>(x) * x;
  // Ranges [0,16) [16,32) [32,40): their sums, added in range order.
  const double s0 = sum_squares(g.data(), 16), s1 = sum_squares(g.data() + 16, 16),
               s2 = sum_squares(g.data() + 32, 8);
  const float expected = static_cast<float>(std::sqrt((s0 + s1) + s2));
  EXPECT_NEAR(expected, std::sqrt(all), 1e-6);
  std::vector<float> h = g;
  EXPECT_EQ(clip_grad_norm(h.data(), 40, 1e9f, 3), expected);
  EXPECT_TRUE(same_bits(h.data(), g.data(), 40));  // far below the threshold: untouched
  EXPECT_EQ(clip_grad_norm(h.data(), 40, 0.5f, 3), expected);
  const float coef = 0.5f / (expected + 1e-6f);
  EXPECT_EQ(h[5], g[5] * coef);
  EXPECT_EQ(norm_from_sums({s0, s1, s2}), expected);
}

// Each owner steps its own range with the global norm: the floats are those of the
// whole-buffer step (clip + AdamW), whichever ranges the buffer is cut into.
TEST(RangeOptimizer, RangesSteppedApartEqualTheWholeBufferBitwise) {
  const int64_t n = 1001;
  std::vector<float> p0(n), g0(n);
  uint64_t x = 12345;
  auto next = [&] {
    x = x * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<float>(static_cast<int64_t>(x >> 40) - (1 << 23)) / (1 << 22);
  };
  for (int64_t i = 0; i < n; ++i) p0[i] = next();
  for (int R : {1, 2, 5, 7}) {
    SCOPED_TRACE(R);
    const AdamWConfig cfg{};
    std::vector<float> whole = p0;
    AdamW adam(n, cfg);
    const auto ranges = flat_ranges(n, R);
    std::vector<RangeOptimizer> owners;
    std::vector<float> zeros(n, 0.f);
    for (const FlatRange& r : ranges)
      owners.emplace_back(r, cfg, p0.data() + r.begin, zeros.data(), zeros.data(), 0);
    for (int step = 0; step < 4; ++step) {
      for (int64_t i = 0; i < n; ++i) g0[i] = next() * (step == 2 ? 50.f : 1.f);  // step 2 clips
      const float lr = 1e-3f * static_cast<float>(step + 1);
      std::vector<float> g = g0;
      const float norm = clip_grad_norm(g.data(), n, 2.f, R);
      adam.step(whole.data(), g.data(), lr);
      std::vector<double> sums;
      for (const FlatRange& r : ranges) sums.push_back(sum_squares(g0.data() + r.begin, r.size()));
      ASSERT_EQ(norm_from_sums(sums), norm);
      std::vector<float> h = g0;
      for (RangeOptimizer& o : owners) o.step(h.data() + o.range().begin, norm, 2.f, lr);
    }
    for (const RangeOptimizer& o : owners) {
      const FlatRange& r = o.range();
      const auto len = static_cast<size_t>(r.size());
      EXPECT_TRUE(same_bits(o.params().data(), whole.data() + r.begin, len));
      EXPECT_TRUE(same_bits(o.adam().m().data(), adam.m().data() + r.begin, len));
      EXPECT_TRUE(same_bits(o.adam().v().data(), adam.v().data() + r.begin, len));
      EXPECT_EQ(o.steps(), 4);
    }
  }
}

}  // namespace
}  // namespace laof::nn
