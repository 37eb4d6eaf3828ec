// The coordinator's view of one data-parallel step (server/coordinator/sharded_step.h).
#include "coordinator/sharded_step.h"

#include <gtest/gtest.h>

#include <vector>

#include "null_outbox.h"

namespace laof::service {
namespace {

ChunkView result(int64_t task, const std::vector<float>& grads, std::vector<double> metrics,
                 double transfer_s, double compute_ms) {
  ChunkView c;
  c.job_id = "j";
  c.worker_id = "w";
  c.step = 0;
  c.attempt = 1;
  c.task = task;
  c.chunk = 0;
  c.n_chunks = 1;
  c.offset = 0;
  c.total_floats = grads.size();
  c.metrics = std::move(metrics);
  c.params_transfer_s = transfer_s;
  c.compute_ms = compute_ms;
  c.data = grads.data();
  c.n = grads.size();
  return c;
}

// Issue 14, defect 7: the parameter transfer time used to be the worker's steady-clock reading
// when the parameters were in minus the coordinator's when it sent them: two clocks, which
// on two hosts have nothing in common (here it came out as 0, on other pairs as days). The
// time that counts is one the worker measured on its own clock and reports as a duration.
TEST(ShardedStep, ParameterTransferIsTimedOnOneClock) {
  ShardedStep step(2, 3, 0, 1);  // 2 shards, 3 gradient floats, no stats, 1 method metric
  EXPECT_EQ(step.begin(0), (std::vector<int64_t>{0, 1}));
  NullOutbox out;
  const std::vector<float> params(3, 0.f), grads = {1.f, 2.f, 3.f};
  step.send(out, "j", "w", TaskKind::kTrainShard, {0, 1}, "spec", 3, 0, {{params.data(), 3}});
  // metrics: the method's loss; the transfer (s, worker's clock) and the compute (ms) in their
  // own fields.
  const ShardedStep::Complete a = step.on_chunk(result(0, grads, {0.5}, 0.004, 2.0));
  EXPECT_EQ(a.task, 0);
  EXPECT_DOUBLE_EQ(a.transfer_s, 0.004);
  EXPECT_DOUBLE_EQ(a.compute_ms, 2.0);
  const ShardedStep::Complete b = step.on_chunk(result(1, grads, {0.5}, 0.0, -1.0));
  EXPECT_EQ(b.task, 1);
  EXPECT_EQ(b.transfer_s, 0.0);  // unknown
  EXPECT_EQ(b.compute_ms, 0.0);  // not a duration
}

// The chunk header carries the timings of chunk 0 into the assembled tensor; later chunks
// carry none and change nothing.
TEST(ShardedStep, TimingFieldsTravelWithChunkZero) {
  const uint64_t total = kChunkFloats + 5;
  std::vector<float> data(total, 1.f);
  TensorAssembly t(total);
  ChunkView c0;
  c0.chunk = 0;
  c0.n_chunks = 2;
  c0.total_floats = total;
  c0.data = data.data();
  c0.n = kChunkFloats;
  c0.metrics = {1.0, 2.0};
  c0.params_transfer_s = 0.25;
  c0.compute_ms = 7.5;
  ChunkView c1 = c0;
  c1.chunk = 1;
  c1.offset = kChunkFloats;
  c1.n = 5;
  c1.metrics.clear();
  c1.params_transfer_s = c1.compute_ms = 0.0;
  ASSERT_EQ(validate(c1, total), "");
  EXPECT_TRUE(t.add(c1));
  EXPECT_TRUE(t.add(c0));
  EXPECT_TRUE(t.complete());
  EXPECT_EQ(t.metrics, (std::vector<double>{1.0, 2.0}));
  EXPECT_EQ(t.params_transfer_s, 0.25);
  EXPECT_EQ(t.compute_ms, 7.5);
}

}  // namespace
}  // namespace laof::service
