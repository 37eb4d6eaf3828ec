// The probe and CCA on cases whose answer is known.
#include <gtest/gtest.h>

#include "methods/cca.h"
#include "methods/probe.h"
#include "nn/rng.h"

namespace laof::methods {
namespace {

// n windows with labels uniform over k actions and latents from `latent(label, rng)`.
template <typename F>
ProbeSet make_set(int n, int d, int k, uint64_t seed, F latent) {
  nn::CounterRng rng(seed, {1});
  ProbeSet s;
  s.n = n;
  for (int i = 0; i < n; ++i) {
    const int y = static_cast<int>(rng.uniform_index(static_cast<uint64_t>(k)));
    s.labels.push_back(y);
    for (int j = 0; j < d; ++j) s.latents.push_back(latent(y, j, rng));
  }
  return s;
}

// A latent that *is* the one-hot true action scores 1.0 on windows it never saw.
TEST(Probe, OneHotActionLatentScoresOne) {
  const int d = 9, k = 9;
  auto one_hot = [](int y, int j, nn::CounterRng&) { return j == y ? 1.f : 0.f; };
  ProbeConfig cfg;
  cfg.min_steps = 300;
  const ProbeResult r =
      probe_discrete(make_set(2000, d, k, 1, one_hot), make_set(700, d, k, 2, one_hot), d, k, cfg);
  EXPECT_EQ(r.score, 1.0);
  EXPECT_EQ(r.n_fit, 2000);
  EXPECT_EQ(r.n_score, 700);
  EXPECT_EQ(r.steps, 300);
}

// Latents at a tiny scale that encode the label are rescued by standardisation; Gaussian noise
// scores the chance level (the most frequent action's share) within 0.03 on held-out windows,
// although an MLP fits its own noisy fit set far better than that.
TEST(Probe, InformativeLatentScoresHighNoiseScoresChance) {
  const int d = 16, k = 4;
  auto good = [](int y, int j, nn::CounterRng& rng) {
    return 1e-4f * ((j == y ? 1.f : 0.f) + 0.1f * rng.normal());
  };
  auto noise = [](int, int, nn::CounterRng& rng) { return rng.normal(); };
  ProbeConfig cfg;
  cfg.min_steps = 400;
  EXPECT_GT(
      probe_discrete(make_set(600, d, k, 3, good), make_set(600, d, k, 4, good), d, k, cfg).score,
      0.97);
  const ProbeResult b =
      probe_discrete(make_set(600, d, k, 5, noise), make_set(4000, d, k, 6, noise), d, k, cfg);
  EXPECT_NEAR(b.score, b.chance, 0.03) << "chance " << b.chance;
  EXPECT_GT(b.fit, b.score + 0.2) << "an MLP should overfit noise on its own fit set";
}

// Epochs: a large fit set runs ceil(epochs * n / batch) steps, a small one min_steps.
TEST(Probe, StepsFollowEpochsWithAFloor) {
  ProbeConfig cfg;  // 3 epochs, batch 128, at least 1500 steps
  EXPECT_EQ(cfg.steps_for(16384), 1500);
  EXPECT_EQ(cfg.steps_for(100000), 3 * 782);
  cfg.min_steps = 0;
  EXPECT_EQ(cfg.steps_for(4562), 3 * 36);
}

TEST(Probe, ContinuousTargetsOfALinearLatent) {
  const int d = 8, a = 2;
  auto make = [&](int n, uint64_t seed) {
    nn::CounterRng rng(seed, {1});
    ProbeSet s;
    s.n = n;
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < d; ++j) s.latents.push_back(rng.normal());
      s.targets.push_back(0.5f * s.latents[static_cast<size_t>(i) * d]);
      s.targets.push_back(-0.3f * s.latents[static_cast<size_t>(i) * d + 1]);
    }
    return s;
  };
  ProbeConfig cfg;
  cfg.min_steps = 600;
  EXPECT_LT(probe_continuous(make(400, 4), make(400, 5), d, a, cfg).score, 0.01);
}

TEST(Probe, BadSetsAreRefusedWithTheReason) {
  ProbeSet empty, one = make_set(4, 2, 2, 1, [](int y, int, nn::CounterRng&) { return 1.f * y; });
  ProbeConfig cfg;
  try {
    probe_discrete(one, empty, 2, 2, cfg);
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("scored set is empty"), std::string::npos) << e.what();
  }
  EXPECT_THROW(probe_discrete(one, one, 2, 1, cfg), std::invalid_argument);  // label 1 of 1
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
