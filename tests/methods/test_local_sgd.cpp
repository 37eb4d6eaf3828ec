// Local SGD (TrainConfig::sync_every > 1, methods/trainer.h): with one micro-shard it is exact
// training; a round is the shard-ordered mean of its replicas; it does not depend on threads;
// it still learns a known dynamics.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>

#include "common/tiny_model.h"
#include "methods/synthetic.h"
#include "methods/trainer.h"
#include "nn/rng.h"

namespace laof {
namespace {

bool same(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

methods::ModelConfig tiny(methods::Method m) {
  return testutil::tiny_model(m);
}

methods::TrainConfig config(int shards, int sync_every, int threads, int64_t steps) {
  methods::TrainConfig t;
  t.batch_size = 4 * shards;
  t.micro_shards = shards;
  t.sync_every = sync_every;
  t.threads = threads;
  t.seed = 3;
  t.schedule = nn::LrSchedule{1e-3f, 2, steps, 0.1f, 0.1f};
  return t;
}

// One replica, averaged with nobody: the same arithmetic as exact steps, bit for bit.
TEST(LocalSgd, OneMicroShardIsExactTraining) {
  methods::LatentActionModel model(tiny(methods::Method::kLaof));
  const auto src = methods::rolling_noise(16, 7);
  methods::Trainer exact(model, config(1, 1, 1, 7), src);
  methods::Trainer local(model, config(1, 3, 1, 7), src);
  while (exact.steps_done() < 7) exact.step();
  int rounds = 0;
  while (local.steps_done() < 7) {
    local.step();
    ++rounds;
  }
  EXPECT_EQ(rounds, 3);  // 3 + 3 + 1 steps
  EXPECT_TRUE(same(exact.params(), local.params()));
  EXPECT_TRUE(same(exact.buffers(), local.buffers()));
  EXPECT_TRUE(same(exact.optimizer().m(), local.optimizer().m()));
  EXPECT_TRUE(same(exact.optimizer().v(), local.optimizer().v()));
  EXPECT_EQ(exact.optimizer().steps(), local.optimizer().steps());
}

// A round = (((X_0 + X_1) + X_2) + X_3) * 1/4 of the replicas' final states, whatever the
// threads; and it is not the exact step (the replicas really diverge).
TEST(LocalSgd, RoundIsTheShardOrderedMeanOfReplicasOnAnyThreads) {
  methods::LatentActionModel model(tiny(methods::Method::kLapo));
  const auto src = methods::rolling_noise(16, 8);
  methods::Trainer one(model, config(4, 2, 1, 6), src), two(model, config(4, 2, 2, 6), src);
  const std::vector<float> x0 = one.state();
  std::vector<float> sum;
  for (int s = 0; s < 4; ++s) {
    nn::ShardBuffers r;
    one.replica_round(0, s, x0.data(), r);
    ASSERT_EQ(static_cast<int64_t>(r.grads.size()), one.state_floats());
    if (s == 0)
      sum = r.grads;
    else
      for (size_t i = 0; i < sum.size(); ++i) sum[i] += r.grads[i];
  }
  for (float& v : sum) v *= 0.25f;
  one.step();
  two.step();
  EXPECT_EQ(one.steps_done(), 2);
  EXPECT_TRUE(same(one.state(), sum));
  EXPECT_TRUE(same(one.state(), two.state()));
  methods::Trainer exact(model, config(4, 1, 1, 6), src);
  exact.step();
  exact.step();
  EXPECT_FALSE(same(exact.params(), one.params()));
  while (one.steps_done() < 6) one.step(), two.step();
  EXPECT_TRUE(same(one.state(), two.state()));
}

// The known dynamics of test_training.cpp (LaofLearnsAKnownDynamics), with rounds of 4 steps
// and 16 samples per replica (with 4 per replica the replicas are too noisy to learn it in 300
// steps: flow loss 0.099, while 16 reach 0.038).
TEST(LocalSgd, LaofStillLearnsAKnownDynamics) {
  methods::LatentActionModel model(tiny(methods::Method::kLaof));
  methods::TrainConfig cfg = config(4, 4, 2, 400);
  cfg.batch_size = 64;
  cfg.schedule = nn::LrSchedule{2e-3f, 10, 400, 0.1f, 0.1f};
  methods::Trainer tr(model, cfg, methods::rolling_noise(16, 21));
  const float no_information = methods::kRollingNoiseNoInformationMse;
  const float first = tr.step().flow;
  float last = first;
  while (tr.steps_done() < 300) last = tr.step().flow;
  std::printf("local SGD (4 replicas, rounds of 4): flow loss %.4f -> %.4f (no information %.2f)\n",
              first, last, no_information);
  EXPECT_GT(first, no_information);
  EXPECT_LT(last, 0.6f * no_information);
}

}  // namespace
}  // namespace laof
