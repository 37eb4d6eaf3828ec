// TailMean: the summary's "last 10 % of the steps" on hand-counted cases.
#include <gtest/gtest.h>

#include "jobs/tail_mean.h"

namespace laof::jobs {
namespace {

TEST(TailMean, AveragesTheLastTenthOfTheStepsCountedFromOne) {
  TailMean t(25);  // keeps max(1, 25 / 10) = 2 steps: 24 and 25
  for (int64_t step = 1; step <= 25; ++step) t.add(step, static_cast<double>(step));
  EXPECT_DOUBLE_EQ(t.mean(), 24.5);
}

TEST(TailMean, KeepsAtLeastTheLastStep) {
  TailMean t(5);
  for (int64_t step = 1; step <= 5; ++step) t.add(step, 10.0 * static_cast<double>(step));
  EXPECT_DOUBLE_EQ(t.mean(), 50.0);
}

TEST(TailMean, ReplayedStepsCountLikeLiveOnesAndNothingIsZero) {
  TailMean none(100);
  EXPECT_DOUBLE_EQ(none.mean(), 0.0);
  TailMean t(100);    // steps 91..100
  t.add(90, 1000.0);  // before the tail: ignored
  t.add(95, 2.0);     // e.g. replayed from metrics.jsonl after a restart
  t.add(100, 4.0);
  EXPECT_DOUBLE_EQ(t.mean(), 3.0);
}

}  // namespace
}  // namespace laof::jobs
