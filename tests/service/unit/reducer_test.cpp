#include "service/reducer.h"

#include <gtest/gtest.h>

#include <cstring>

#include "jobs/job_spec.h"
#include "nn/rng.h"

namespace laof::service {
namespace {

// Shards arriving in any order reduce to exactly nn::run_shards' sum, bit for bit, using
// real shard gradients of a tiny model.
TEST(ShardReducer, BitwiseEqualToRunShardsInAnyArrivalOrder) {
  proto::JobSpec spec = jobs::parse_spec(R"(training {
      data { synthetic: "rolling_noise" }
      model { method: "laof" image_size: 16 impala_channels: [4, 8, 8] impala_features: 16
              unet_base: 4 }
      steps: 3 batch_size: 10 micro_shards: 5 seed: 3 })");
  jobs::TrainingRun run(jobs::training_setup(spec));
  const nn::ParamStore& store = run.model.store();
  const int n = 5;
  std::vector<nn::ShardBuffers> shards(n);
  for (int s = 0; s < n; ++s) {
    shards[static_cast<size_t>(s)] = nn::ShardBuffers::zeros(store, methods::kNumMetrics);
    run.trainer.shard_gradient(0, s, shards[static_cast<size_t>(s)]);
  }
  std::vector<nn::ShardBuffers> scratch;
  nn::ShardBuffers& expect = nn::run_shards(
      store, n, 3, methods::kNumMetrics,
      [&](int s, nn::ShardBuffers& out) { run.trainer.shard_gradient(0, s, out); }, scratch);
  for (const std::vector<int>& order : {std::vector<int>{4, 2, 0, 3, 1}, {0, 1, 2, 3, 4}}) {
    ShardReducer r(n, store.params.total(), store.stats.total(), methods::kNumMetrics);
    for (int s : order) {
      const auto& b = shards[static_cast<size_t>(s)];
      std::vector<float> data(b.grads);
      data.insert(data.end(), b.stats.begin(), b.stats.end());
      EXPECT_FALSE(r.complete());
      EXPECT_TRUE(r.put(s, data, b.metrics));
      EXPECT_FALSE(r.put(s, data, b.metrics));  // duplicates are refused
    }
    nn::ShardBuffers& got = r.reduce();
    ASSERT_EQ(got.grads.size(), expect.grads.size());
    EXPECT_EQ(0, std::memcmp(got.grads.data(), expect.grads.data(), got.grads.size() * 4));
    EXPECT_EQ(0, std::memcmp(got.stats.data(), expect.stats.data(), got.stats.size() * 4));
    EXPECT_EQ(got.metrics, expect.metrics);
  }
}

TEST(ShardReducer, RefusesWrongSizesAndShards) {
  ShardReducer r(2, 3, 1, 2);
  EXPECT_FALSE(r.put(2, {1, 2, 3, 4}, {0, 0}));
  EXPECT_FALSE(r.put(-1, {1, 2, 3, 4}, {0, 0}));
  EXPECT_FALSE(r.put(0, {1, 2, 3}, {0, 0}));
  EXPECT_FALSE(r.put(0, {1, 2, 3, 4}, {0}));
  EXPECT_TRUE(r.put(0, {1, 2, 3, 4}, {0, 0}));
  EXPECT_EQ(r.missing(), 1);
  EXPECT_THROW(r.reduce(), std::logic_error);
}

}  // namespace
}  // namespace laof::service
