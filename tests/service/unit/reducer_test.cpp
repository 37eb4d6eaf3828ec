#include "transport/reducer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <utility>

#include "jobs/job_spec.h"
#include "nn/rng.h"

namespace laof::service {
namespace {

// Real shard gradients of a tiny model at one step: shards[s] for s < n (batch 2n), and the
// state they came from.
struct StepShards {
  jobs::TrainingRun run;
  std::vector<nn::ShardBuffers> shards;
  StepShards(int n, int seed, int64_t step)
      : run(jobs::training_setup(jobs::parse_spec(
            R"(training {
      data { synthetic: "rolling_noise" }
      model { method: "laof" image_size: 16 impala_channels: [4, 8, 8] impala_features: 16
              unet_base: 4 }
      steps: 3 batch_size: )" +
            std::to_string(2 * n) + " micro_shards: " + std::to_string(n) +
            " seed: " + std::to_string(seed) + " }"))),
        shards(static_cast<size_t>(n)) {
    for (int s = 0; s < n; ++s) {
      shards[static_cast<size_t>(s)] = nn::ShardBuffers::zeros(store(), methods::kNumMetrics);
      run.trainer.shard_gradient(step, s, shards[static_cast<size_t>(s)]);
    }
  }
  const nn::ParamStore& store() const { return run.model.store(); }
};

// A shard's result as ShardReducer::put takes it: grads | stats.
std::vector<float> put_data(const nn::ShardBuffers& b) {
  std::vector<float> data(b.grads);
  data.insert(data.end(), b.stats.begin(), b.stats.end());
  return data;
}

// Shards arriving in any order reduce to exactly nn::run_shards' sum, bit for bit, using
// real shard gradients of a tiny model.
TEST(ShardReducer, BitwiseEqualToRunShardsInAnyArrivalOrder) {
  const int n = 5;
  StepShards step(n, 3, 0);
  jobs::TrainingRun& run = step.run;
  const nn::ParamStore& store = step.store();
  const std::vector<nn::ShardBuffers>& shards = step.shards;
  std::vector<nn::ShardBuffers> scratch;
  nn::ShardBuffers& expect = nn::run_shards(
      store, n, 3, methods::kNumMetrics,
      [&](int s, nn::ShardBuffers& out) { run.trainer.shard_gradient(0, s, out); }, scratch);
  for (const std::vector<int>& order : {std::vector<int>{4, 2, 0, 3, 1}, {0, 1, 2, 3, 4}}) {
    ShardReducer r(n, store.params.total(), store.stats.total(), methods::kNumMetrics);
    for (int s : order) {
      const auto& b = shards[static_cast<size_t>(s)];
      const std::vector<float> data = put_data(b);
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

// The reduction made before the last shard was in (what ShardReducer::reduce() did until it
// folded shards as they arrived): every shard buffered, then ((s0 + s1) + s2) + ...
nn::ShardBuffers reduce_after_last(const std::vector<nn::ShardBuffers>& shards) {
  nn::ShardBuffers total = shards[0];
  for (size_t s = 1; s < shards.size(); ++s) total.accumulate(shards[s]);
  return total;
}

// Shards fold into the total as soon as they and every lower-numbered one are in; the rest
// wait. Out-of-order arrivals give, bit for bit, nn::run_shards' sum and the
// reduce-after-the-last-shard sum.
TEST(ShardReducer, FoldsAsShardsArriveBitwiseLikeRunShards) {
  const int n = 6;
  StepShards step(n, 5, 1);
  jobs::TrainingRun& run = step.run;
  const nn::ParamStore& store = step.store();
  const std::vector<nn::ShardBuffers>& shards = step.shards;
  std::vector<nn::ShardBuffers> scratch;
  const nn::ShardBuffers expect = nn::run_shards(
      store, n, 2, methods::kNumMetrics,
      [&](int s, nn::ShardBuffers& out) { run.trainer.shard_gradient(1, s, out); }, scratch);
  const nn::ShardBuffers before = reduce_after_last(shards);
  ShardReducer r(n, store.params.total(), store.stats.total(), methods::kNumMetrics);
  // Each order with the (folded, buffered) counts expected after each put.
  struct Case {
    std::vector<int> order;
    std::vector<std::pair<int, int>> after;
  };
  const std::vector<Case> cases = {
      {{3, 1, 5, 0, 2, 4}, {{0, 1}, {0, 2}, {0, 3}, {2, 2}, {4, 1}, {6, 0}}},
      {{5, 4, 3, 2, 1, 0}, {{0, 1}, {0, 2}, {0, 3}, {0, 4}, {0, 5}, {6, 0}}},
      {{0, 1, 2, 3, 4, 5}, {{1, 0}, {2, 0}, {3, 0}, {4, 0}, {5, 0}, {6, 0}}},
      {{0, 2, 1, 4, 5, 3}, {{1, 0}, {1, 1}, {3, 0}, {3, 1}, {3, 2}, {6, 0}}},
  };
  for (const Case& c : cases) {
    r.reset();  // the same reducer across steps, as ShardedStep uses it
    for (size_t k = 0; k < c.order.size(); ++k) {
      const int s = c.order[k];
      const auto& b = shards[static_cast<size_t>(s)];
      const std::vector<float> data = put_data(b);
      EXPECT_FALSE(r.complete());
      ASSERT_TRUE(r.put(s, data, b.metrics));
      EXPECT_FALSE(r.put(s, data, b.metrics));  // a duplicate changes nothing
      EXPECT_EQ(r.folded(), c.after[k].first) << "after shard " << s;
      EXPECT_EQ(r.buffered(), c.after[k].second) << "after shard " << s;
    }
    ASSERT_TRUE(r.complete());
    const nn::ShardBuffers& got = r.reduce();
    for (const nn::ShardBuffers* want : {&expect, &before}) {
      ASSERT_EQ(got.grads.size(), want->grads.size());
      ASSERT_EQ(got.stats.size(), want->stats.size());
      EXPECT_EQ(0, std::memcmp(got.grads.data(), want->grads.data(), got.grads.size() * 4));
      EXPECT_EQ(0, std::memcmp(got.stats.data(), want->stats.data(), got.stats.size() * 4));
      ASSERT_EQ(got.metrics.size(), want->metrics.size());
      EXPECT_EQ(0, std::memcmp(got.metrics.data(), want->metrics.data(), got.metrics.size() * 8));
    }
    EXPECT_EQ(0, std::memcmp(r.reduce().grads.data(), expect.grads.data(),
                             expect.grads.size() * 4));  // reduce() twice: the same sum
  }
}

// Shard 0 is copied into the total, not added to zeros: a -0 stays -0 (0 + -0 is +0).
TEST(ShardReducer, KeepsNegativeZeroOfTheFirstShard) {
  ShardReducer r(2, 2, 1, 1);
  ASSERT_TRUE(r.put(1, {-0.f, 1.f, -0.f}, {-0.0}));
  ASSERT_TRUE(r.put(0, {-0.f, 2.f, 3.f}, {-0.0}));
  const nn::ShardBuffers& t = r.reduce();
  EXPECT_TRUE(std::signbit(t.grads[0]));  // -0 + -0 = -0
  EXPECT_EQ(t.grads[1], 3.f);
  EXPECT_EQ(t.stats[0], 3.f);
  EXPECT_TRUE(std::signbit(t.metrics[0]));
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
