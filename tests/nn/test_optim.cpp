// AdamW, the learning-rate schedule and clipping against hand-computed values.
#include <gtest/gtest.h>

#include <cmath>

#include "nn/optim/adamw.h"
#include "nn/optim/clip.h"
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
