// Rollouts that measure (issue 15 item 4): the standard error on a hand-computed case, and
// rollouts in fixed groups of seeds give bitwise the same result for any thread count, each
// episode's return independent of how many episodes run after it.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "jobs/latent_policy.h"
#include "jobs/rollout.h"
#include "jobs/run.h"
#include "jobs_test_util.h"

namespace laof::jobs {
namespace {

test::TinyFishCleanup cleanup;

TEST(MeanAndSe, HandComputed) {
  // Mean 2.5; sample variance (2.25 + 0.25 + 0.25 + 2.25) / 3 = 5/3; se = sqrt(5/3) / 2.
  const MeanSe m = mean_and_se({1.0, 2.0, 3.0, 4.0});
  EXPECT_DOUBLE_EQ(m.mean, 2.5);
  EXPECT_DOUBLE_EQ(m.se, std::sqrt(5.0 / 3.0) / 2.0);
  EXPECT_DOUBLE_EQ(mean_and_se({0.0, 0.0, 1.0, 1.0}).se, std::sqrt(1.0 / 3.0) / 2.0);
  EXPECT_TRUE(std::isnan(mean_and_se({7.0}).se));
  EXPECT_THROW(mean_and_se({}), std::invalid_argument);
}

void expect_same(const RolloutResult& a, const RolloutResult& b) {
  EXPECT_EQ(a.episodes, b.episodes);
  EXPECT_EQ(a.returns, b.returns);
  EXPECT_EQ(a.successes, b.successes);
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.mean_return, b.mean_return);
  EXPECT_EQ(a.std_return, b.std_return);
  EXPECT_EQ(a.mean_return_se, b.mean_return_se);
  EXPECT_EQ(a.normalised_return, b.normalised_return);
  EXPECT_EQ(a.normalised_return_se, b.normalised_return_se);
  EXPECT_EQ(a.success_rate, b.success_rate);
  EXPECT_EQ(a.success_rate_se, b.success_rate_se);
}

TEST(Rollouts, GroupsOfSeedsGiveBitwiseTheSameResultForAnyThreadCount) {
  const proto::JobSpec spec =
      parse_spec("name: \"r\" training { data { dataset_dir: \"" + test::tiny_fish() +
                 "\" } model { method: \"bc\" image_size: 16 impala_channels: [4, 8, 8] "
                 "impala_features: 32 } steps: 1 batch_size: 16 micro_shards: 4 "
                 "distill { steps: 1 } decoder { episodes: 40 max_episode_steps: 30 } }");
  TrainingRun run(training_setup(spec), 1);
  const LatentPolicy policy(run.setup.model, 0, action_outputs(run.setup.model));
  const std::vector<float> params = policy.store.init_params(11);
  // 40 episodes: groups of 16, 16 and 8 seeds.
  const RolloutResult one = rollout_policy(policy, params, *run.data, run.setup, 1);
  const RolloutResult two = rollout_policy(policy, params, *run.data, run.setup, 2);
  const RolloutResult three = rollout_policy(policy, params, *run.data, run.setup, 3);
  expect_same(one, two);
  expect_same(one, three);
  ASSERT_EQ(one.returns.size(), 40u);
  EXPECT_GT(one.mean_return_se, 0.0);  // the returns differ: the comparison means something
  EXPECT_TRUE(one.has_levels);
  EXPECT_DOUBLE_EQ(one.normalised_return_se,
                   one.mean_return_se / std::abs(one.expert_return - one.random_return));
  // The first group's episodes do not depend on the episodes after them.
  TrainingSetup first = run.setup;
  first.decoder.episodes = kRolloutGroup;
  const RolloutResult alone = rollout_policy(policy, params, *run.data, first, 2);
  EXPECT_EQ(alone.returns, std::vector<double>(one.returns.begin(), one.returns.begin() + 16));
  // The second group is seeds rollout_seed + 16 .. + 31.
  first.decoder.rollout_seed += kRolloutGroup;
  const RolloutResult later = rollout_policy(policy, params, *run.data, first, 1);
  EXPECT_EQ(later.returns, std::vector<double>(one.returns.begin() + 16, one.returns.begin() + 32));
}

}  // namespace
}  // namespace laof::jobs
