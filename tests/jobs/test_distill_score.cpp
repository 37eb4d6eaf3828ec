// Stage 2 scored against the latent's variance (issue 15 item 2): the variance on a
// hand-computed case, a policy that outputs the mean latent scores ratio 1, and a short
// distillation on the tiny fish data lowers the logged ratio curve, which a whole job reports
// in its summary and metrics.jsonl. (There the policy first loses its random-init offset: the
// ratio falls from ~900 to ~1.1 over a few hundred steps but not below 1, because the latent of
// a 2-step stage-1 IDM is not predictable from o_t; the test pins only the fall.)
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "jobs/latent_policy.h"
#include "jobs/run.h"
#include "jobs_test_util.h"

namespace laof::jobs {
namespace {

test::TinyFishCleanup cleanup;

constexpr uint64_t kStream = 0x6576616cULL;

TEST(LatentVariance, HandComputedOverChunks) {
  // Rows (1, 2), (3, 6) | (5, 10): means (3, 6); squared deviations 4 + 0 + 4 and 16 + 0 + 16.
  nn::Tensor a = nn::Tensor::empty({2, 2}), b = nn::Tensor::empty({1, 2});
  a[0] = 1.f, a[1] = 2.f, a[2] = 3.f, a[3] = 6.f;
  b[0] = 5.f, b[1] = 10.f;
  EXPECT_DOUBLE_EQ(latent_variance({a, b}), 40.0 / 6.0);
  EXPECT_DOUBLE_EQ(latent_variance({b}), 0.0);
  EXPECT_THROW(latent_variance({}), std::invalid_argument);
}

proto::JobSpec job(int64_t distill_steps) {
  return parse_spec(
      "name: \"d\" training { data { dataset_dir: \"" + test::tiny_fish() +
      "\" } model { method: \"laof_action\" image_size: 16 impala_channels: [4, 8, 8] "
      "impala_features: 32 unet_base: 4 } steps: 2 batch_size: 16 micro_shards: 4 "
      "action_ratio: 0.1 optim { lr: 1e-3 } probe { steps: 20 fit_windows: 128 } "
      "distill { steps: " +
      std::to_string(distill_steps) +
      " lr: 3e-3 warmup_steps: 1 } decoder { steps: 5 episodes: 2 max_episode_steps: 5 } }");
}

TEST(DistillScore, MeanLatentPolicyScoresRatioOne) {
  TrainingRun run(training_setup(job(1)), 1);
  Distiller dist(run.model, run.trainer.params(), run.trainer.buffers(), *run.data, run.setup, 1);
  dist.prepare_test(Pool::kTest, kStream, 100);
  const std::vector<nn::Tensor>& z = dist.test_latents();
  const int d = run.setup.model.latent_dim();
  // The policy's head: weights 0, bias the mean latent of the test windows.
  std::vector<double> mean(static_cast<size_t>(d), 0.0);
  int64_t n = 0;
  for (const nn::Tensor& t : z) {
    for (int64_t i = 0; i < t.size(); ++i) mean[static_cast<size_t>(i % d)] += t[i];
    n += t.dim(0);
  }
  const nn::Layout& layout = dist.policy().store.params;
  const nn::Slot& w = layout.slot(dist.policy().head.w);
  const nn::Slot& b = layout.slot(dist.policy().head.b);
  std::fill_n(dist.params().begin() + w.offset, w.size, 0.f);
  for (int j = 0; j < d; ++j)
    dist.params()[static_cast<size_t>(b.offset + j)] =
        static_cast<float>(mean[static_cast<size_t>(j)] / static_cast<double>(n));
  const DistillTestScore s = dist.test_score();
  EXPECT_EQ(s.windows, 100);
  EXPECT_GT(s.variance, 0.0);
  EXPECT_DOUBLE_EQ(s.variance, latent_variance(z));
  // Only the mean's rounding to float separates the two.
  EXPECT_NEAR(s.ratio, 1.0, 1e-5);
  EXPECT_DOUBLE_EQ(s.ratio, s.mse / s.variance);
}

TEST(DistillScore, RatioFallsDuringAShortDistillationAndIsReported) {
  RunOptions o;
  o.out_dir = test::temp_dir("distill_score");
  o.threads = 1;
  const proto::RunSummary s = run_training_job(job(40), o);
  EXPECT_EQ(s.distill_test_windows(), 256);
  EXPECT_GT(s.distill_test_variance(), 0.0);
  EXPECT_DOUBLE_EQ(s.distill_test_mse_ratio(), s.distill_test_mse() / s.distill_test_variance());
  // The curve: before the first step and every 40 / 20 = 2 steps.
  std::ifstream in(o.out_dir + "/metrics.jsonl");
  std::vector<double> curve;
  const std::string key = "\"distill/test_mse_ratio\":";
  for (std::string line; std::getline(in, line);)
    if (const size_t at = line.find(key); at != std::string::npos)
      curve.push_back(std::stod(line.substr(at + key.size())));
  ASSERT_EQ(curve.size(), 21u);
  EXPECT_NEAR(curve.back(), s.distill_test_mse_ratio(), 1e-6);
  EXPECT_LT(curve.back(), 0.2 * curve.front())
      << ::testing::PrintToString(curve) << " -> " << curve.back();
  std::filesystem::remove_all(o.out_dir);
}

}  // namespace
}  // namespace laof::jobs
