// The (step, shard) <-> task id mapping of data-parallel steps (transport/task_ids.h).
#include "transport/task_ids.h"

#include <gtest/gtest.h>

#include <set>

namespace laof::service {
namespace {

TEST(TaskIds, StepAndShardRoundTripAndStepsDoNotOverlap) {
  for (int n : {1, 2, 3, 8, 64}) {
    std::set<int64_t> seen;
    for (int64_t step : {int64_t{0}, int64_t{1}, int64_t{7}, int64_t{123456789}}) {
      EXPECT_EQ(first_task_of_step(step, n), shard_task_id(step, 0, n));
      for (int shard = 0; shard < n; ++shard) {
        const int64_t t = shard_task_id(step, shard, n);
        EXPECT_EQ(t, step * n + shard);  // the ids of the journal and of earlier versions
        const ShardTask back = shard_task(t, n);
        EXPECT_EQ(back.step, step);
        EXPECT_EQ(back.shard, shard);
        EXPECT_TRUE(seen.insert(t).second) << "task " << t << " twice";
      }
    }
  }
}

TEST(TaskIds, InvalidArgumentsThrow) {
  EXPECT_THROW(shard_task_id(0, 2, 2), std::invalid_argument);   // shard out of range
  EXPECT_THROW(shard_task_id(0, -1, 2), std::invalid_argument);  // negative shard
  EXPECT_THROW(shard_task_id(0, 0, 0), std::invalid_argument);   // no shards
  EXPECT_THROW(shard_task(-1, 4), std::invalid_argument);        // negative task
  EXPECT_THROW(shard_task(5, 0), std::invalid_argument);
}

}  // namespace
}  // namespace laof::service
