// The probe and CCA on cases whose answer is known.
#include <gtest/gtest.h>

#include "methods/cca.h"
#include "methods/probe.h"
#include "nn/rng.h"

namespace laof::methods {
namespace {

// Latents that encode the label (a scaled one-hot plus noise, at a tiny scale: standardising
// must rescue it) are probed to ~100 %; pure noise sits near chance on the held-out part while
// it can be fitted on the part it trained on.
TEST(Probe, InformativeLatentScoresHighNoiseScoresChance) {
  const int n = 600, d = 16, k = 4;
  nn::CounterRng rng(3, {1});
  std::vector<int> y(n);
  std::vector<float> good(static_cast<size_t>(n) * d), noise(static_cast<size_t>(n) * d);
  for (int i = 0; i < n; ++i) {
    y[static_cast<size_t>(i)] = static_cast<int>(rng.uniform_index(k));
    for (int j = 0; j < d; ++j) {
      good[static_cast<size_t>(i) * d + j] =
          1e-4f * ((j == y[static_cast<size_t>(i)] ? 1.f : 0.f) + 0.1f * rng.normal());
      noise[static_cast<size_t>(i) * d + j] = rng.normal();
    }
  }
  ProbeConfig cfg;
  cfg.steps = 400;
  const ProbeResult a = probe_discrete(good, n, d, y, k, cfg);
  EXPECT_GT(a.held_out, 0.97);
  const ProbeResult b = probe_discrete(noise, n, d, y, k, cfg);
  EXPECT_LT(b.held_out, b.chance + 0.12);
  EXPECT_GT(b.fit, b.held_out + 0.2) << "an MLP should overfit noise on its own part";
  EXPECT_EQ(a.n_fit + a.n_held_out, n);
}

TEST(Probe, ContinuousTargetsOfALinearLatent) {
  const int n = 400, d = 8, a = 2;
  nn::CounterRng rng(4, {1});
  std::vector<float> z(static_cast<size_t>(n) * d), t(static_cast<size_t>(n) * a);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < d; ++j) z[static_cast<size_t>(i) * d + j] = rng.normal();
    t[static_cast<size_t>(i) * a] = 0.5f * z[static_cast<size_t>(i) * d];
    t[static_cast<size_t>(i) * a + 1] = -0.3f * z[static_cast<size_t>(i) * d + 1];
  }
  ProbeConfig cfg;
  cfg.steps = 600;
  EXPECT_LT(probe_continuous(z, n, d, t, a, cfg).held_out, 0.01);
}

TEST(Cca, LinearRelationIsOneNoiseIsSmall) {
  const int n = 2000, p = 6;
  const std::vector<float> x = gaussian_noise(n, p, 1);
  std::vector<float> y(static_cast<size_t>(n) * 2);
  for (int i = 0; i < n; ++i) {
    y[static_cast<size_t>(i) * 2] =
        2.f * x[static_cast<size_t>(i) * p] - x[static_cast<size_t>(i) * p + 3];
    y[static_cast<size_t>(i) * 2 + 1] = x[static_cast<size_t>(i) * p + 5];
  }
  const CcaResult r = cca(x, n, p, y, 2);
  ASSERT_EQ(r.correlations.size(), 2u);
  EXPECT_GT(r.correlations[1], 0.999);
  const CcaResult c = cca(gaussian_noise(n, p, 9), n, p, y, 2);
  EXPECT_LT(c.first(), 0.1);
}

TEST(Cca, OneHotActions) {
  const int n = 1500, k = 5;
  nn::CounterRng rng(2, {1});
  std::vector<int> a(n);
  for (auto& v : a) v = static_cast<int>(rng.uniform_index(k));
  // X = one-hot(a) seen through a random rotation plus noise: correlations near 1.
  std::vector<float> x(static_cast<size_t>(n) * 8);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < 8; ++j)
      x[static_cast<size_t>(i) * 8 + j] =
          (j % k == a[static_cast<size_t>(i)] ? 1.f : 0.f) + 0.05f * rng.normal();
  const CcaResult r = cca(x, n, 8, one_hot(a, k), k);
  EXPECT_EQ(r.correlations.size(), static_cast<size_t>(k - 1));
  EXPECT_GT(r.mean(), 0.95);
}

}  // namespace
}  // namespace laof::methods
