#include "coordinator/cost_model.h"

#include <gtest/gtest.h>

namespace laof::service {
namespace {

TEST(CostModel, StarTrafficCountsTheCoordinatorAndTheBusiestWorker) {
  // 8 shards on 2 workers: the parameters (1000 floats) go out twice, 8 results (1100 floats)
  // come in; the busiest worker gets the parameters once and sends 4 results.
  StepTraffic t = star_traffic(2, 8, 1000, 1100);
  EXPECT_EQ(t.coord_out, 8000u);
  EXPECT_EQ(t.coord_in, 35200u);
  EXPECT_EQ(t.worker_in, 4000u);
  EXPECT_EQ(t.worker_out, 17600u);
  // More workers than shards: only 8 hold one; 3 shards on 2 workers: the busiest sends 2.
  t = star_traffic(16, 8, 1000, 1100);
  EXPECT_EQ(t.coord_out, 32000u);
  EXPECT_EQ(t.coord_in, 35200u);
  EXPECT_EQ(t.worker_out, 4400u);
  EXPECT_EQ(star_traffic(2, 3, 10, 10).worker_out, 80u);
  EXPECT_EQ(star_traffic(0, 3, 10, 10).coord_in, 0u);
}

TEST(CostModel, ShardedTrafficTakesTheCoordinatorOutOfTheDataPath) {
  // 8 workers, 8 shards, 8 ranges of 100 floats (P = 800), 10 buffer floats, 5 stats floats:
  // the coordinator sends the buffers to 8 workers and gets 8 shards' statistics; a worker
  // sends 7 slices of 100 and its statistics, and its range to the 7 others; it gets 7 slices
  // of its range, the 7 other ranges and the buffers.
  StepTraffic t = sharded_traffic(8, 8, 8, 800, 10, 5, false);
  EXPECT_EQ(t.coord_out, 8u * 10 * 4);
  EXPECT_EQ(t.coord_in, 8u * 5 * 4);
  EXPECT_EQ(t.worker_out, (700u + 5 + 700) * 4);
  EXPECT_EQ(t.worker_in, (700u + 700 + 10) * 4);
  EXPECT_EQ(busiest_bytes(t), t.worker_in + t.worker_out);
  EXPECT_EQ(busiest_direction(t), t.worker_in);
  // Multicast: the range goes out once. One worker: it owns everything, sends statistics.
  EXPECT_EQ(sharded_traffic(8, 8, 8, 800, 10, 5, true).worker_out, (700u + 5 + 100) * 4);
  t = sharded_traffic(1, 4, 8, 800, 10, 5, false);
  EXPECT_EQ(t.worker_out, 4u * 5 * 4);
  EXPECT_EQ(t.worker_in, 10u * 4);
  // The star's figures for the same pool, for contrast: the coordinator moves 16 x P.
  EXPECT_GT(busiest_bytes(star_traffic(8, 8, 810, 805)), 4 * busiest_bytes(t));
}

TEST(CostModel, ShardWaves) {
  EXPECT_EQ(shard_waves(8, 1), 8);
  EXPECT_EQ(shard_waves(8, 3), 3);
  EXPECT_EQ(shard_waves(8, 8), 1);
  EXPECT_EQ(shard_waves(8, 0), 8);
  EXPECT_EQ(shard_waves(0, 4), 0);
}

TEST(CostModel, FitsTheCostPerByteAndPredicts) {
  // Made from shard_ms 10, aggregate_ms 5, 1e-6 ms per byte:
  //   1 worker, 4 waves, 1 MB: 40 + 5 + 1 = 46;  2 workers, 2 waves, 2 MB: 20 + 5 + 2 = 27.
  std::vector<CostSample> runs(2);
  runs[0] = {1, 4, 1, 46.0, 10.0, 5.0, 600000, 400000, 0, 0};
  runs[1] = {2, 4, 2, 27.0, 10.5, 6.0, 1200000, 800000, 0, 0};  // (its shard/aggregate ms unused)
  const CostModel m = fit_cost_model(runs);
  EXPECT_EQ(m.shard_ms, 10.0);  // from the run with the fewest workers
  EXPECT_EQ(m.aggregate_ms, 5.0);
  EXPECT_DOUBLE_EQ(m.ms_per_byte, 1e-6);
  // 3 MB in, 1 MB out, 1 wave, on 1 GB/s: 10 + 5 + 4 (software) + 3 (the link's busier way).
  StepTraffic t;
  t.coord_in = 3000000;
  t.coord_out = 1000000;
  EXPECT_DOUBLE_EQ(predict_step_ms(m, t, 1, 1e9), 22.0);
  EXPECT_DOUBLE_EQ(predict_step_ms(m, t, 2, 0.0), 29.0);  // no link term
}

TEST(CostModel, NegativeResidualsGiveNoCostPerByte) {
  const CostModel m = fit_cost_model({{1, 2, 1, 10.0, 10.0, 5.0, 100, 100, 0, 0}});
  EXPECT_EQ(m.ms_per_byte, 0.0);
  EXPECT_EQ(fit_cost_model({}).ms_per_byte, 0.0);
}

}  // namespace
}  // namespace laof::service
