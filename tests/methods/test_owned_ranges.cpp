// The sharded reduction's arithmetic (issue 14) in one process: shard gradients summed in
// shard order, each fixed range's sum of squares, the norm combined in range order, every
// range stepped by its own RangeOptimizer and the step's bookkeeping by apply_elsewhere --
// what the service's owners and coordinator do -- equals Trainer::step with the same
// reduce_ranges, bit for bit. (reduce_ranges 1 is the plain sum: the expected SHA-256s of the
// training tests did not change.)
#include <gtest/gtest.h>

#include <cstring>

#include "common/tiny_model.h"
#include "methods/synthetic.h"
#include "methods/trainer.h"
#include "nn/optim/clip.h"
#include "nn/optim/range_optimizer.h"
#include "nn/optim/ranges.h"

namespace laof {
namespace {

bool same(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

methods::TrainConfig config(int ranges) {
  methods::TrainConfig t;
  t.batch_size = 12;
  t.micro_shards = 3;
  t.threads = 1;
  t.seed = 5;
  t.reduce_ranges = ranges;
  t.clip_norm = 0.05f;  // small: every step clips, so the norm's bits matter
  t.schedule = nn::LrSchedule{1e-3f, 2, 6, 0.1f, 0.1f};
  return t;
}

TEST(OwnedRanges, OwnersAndApplyElsewhereEqualTheTrainerStep) {
  methods::LatentActionModel model(testutil::tiny_model());
  const auto src = methods::rolling_noise(16, 7);
  const int R = 5;
  methods::Trainer reference(model, config(R), src);
  methods::Trainer coordinator(model, config(R), src);
  const nn::ParamStore& store = model.store();
  const auto ranges = nn::flat_ranges(store.params.total(), R);
  std::vector<nn::RangeOptimizer> owners;
  const std::vector<float> zeros(coordinator.params().size(), 0.f);
  for (const nn::FlatRange& r : ranges)
    owners.emplace_back(r, nn::AdamWConfig{}, coordinator.params().data() + r.begin, zeros.data(),
                        zeros.data(), 0);
  std::vector<float> params = coordinator.params();  // what the workers hold
  methods::Trainer worker(model, config(R), src);
  for (int step = 0; step < 6; ++step) {
    const methods::StepMetrics expected = reference.step();
    worker.params() = params;
    worker.buffers() = coordinator.buffers();
    nn::ShardBuffers total = nn::ShardBuffers::zeros(store, methods::kNumMetrics);
    for (int s = 0; s < 3; ++s) {
      nn::ShardBuffers one = nn::ShardBuffers::zeros(store, methods::kNumMetrics);
      worker.shard_gradient(step, s, one);
      if (s == 0)
        total = one;
      else
        total.accumulate(one);
    }
    std::vector<double> sums;
    for (const nn::FlatRange& r : ranges)
      sums.push_back(nn::sum_squares(total.grads.data() + r.begin, r.size()));
    const float norm = nn::norm_from_sums(sums);
    const float lr = coordinator.config().schedule.lr(step);
    for (nn::RangeOptimizer& o : owners) {
      o.step(total.grads.data() + o.range().begin, norm, 0.05f, lr);
      std::copy(o.params().begin(), o.params().end(), params.begin() + o.range().begin);
    }
    const methods::StepMetrics got = coordinator.apply_elsewhere(total, norm);
    EXPECT_EQ(got.grad_norm, expected.grad_norm);
    EXPECT_EQ(got.loss, expected.loss);
    EXPECT_EQ(got.perplexity, expected.perplexity);
    EXPECT_EQ(got.lr, expected.lr);
    EXPECT_GT(expected.grad_norm, 0.05f);  // clipped
  }
  EXPECT_TRUE(same(params, reference.params()));
  EXPECT_TRUE(same(coordinator.buffers(), reference.buffers()));
  EXPECT_EQ(coordinator.steps_done(), 6);
  for (const nn::RangeOptimizer& o : owners) {
    const auto b = static_cast<std::ptrdiff_t>(o.range().begin);
    EXPECT_TRUE(std::equal(o.adam().m().begin(), o.adam().m().end(),
                           reference.optimizer().m().begin() + b));
    EXPECT_TRUE(std::equal(o.adam().v().begin(), o.adam().v().end(),
                           reference.optimizer().v().begin() + b));
  }
}

TEST(OwnedRanges, TooManyRangesAndLocalSgdAreErrors) {
  methods::LatentActionModel model(testutil::tiny_model());
  const auto src = methods::rolling_noise(16, 7);
  methods::TrainConfig many = config(1 << 20);
  EXPECT_THROW(methods::Trainer(model, many, src), std::invalid_argument);
  methods::TrainConfig local = config(4);
  local.sync_every = 2;
  EXPECT_THROW(methods::Trainer(model, local, src), std::invalid_argument);
}

}  // namespace
}  // namespace laof
