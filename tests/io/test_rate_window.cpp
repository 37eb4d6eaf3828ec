// RateWindow (issue 14 "monitoring a pool"): current rates from explicit timestamps, so every
// case is counted by hand and nothing depends on the machine's speed.
#include <gtest/gtest.h>

#include <stdexcept>

#include "io/rate_window.h"

namespace laof::io {
namespace {

TEST(RateWindow, AMeterYoungerThanItsWindowDividesByItsAge) {
  RateWindow r(1000, 30000);  // started at t = 1 s
  EXPECT_DOUBLE_EQ(r.per_second(1000), 0.0);
  r.add(2000, 64);                             // 64 samples in the first second
  EXPECT_DOUBLE_EQ(r.per_second(2000), 64.0);  // not 64 / 30
  r.add(5000, 64);                             // 128 samples in 4 s
  EXPECT_DOUBLE_EQ(r.per_second(5000), 32.0);
  EXPECT_DOUBLE_EQ(r.total(), 128.0);
}

TEST(RateWindow, OnlyTheLastWindowCountsNotTheAverageSinceTheStart) {
  RateWindow r(0, 10000);
  for (int64_t t = 1000; t <= 10000; t += 1000) r.add(t, 100);  // 100/s for 10 s
  EXPECT_DOUBLE_EQ(r.per_second(10000), 100.0);
  for (int64_t t = 11000; t <= 20000; t += 1000) r.add(t, 10);  // then 10/s
  EXPECT_DOUBLE_EQ(r.per_second(20000), 10.0);                  // since the start: 55/s
  EXPECT_DOUBLE_EQ(r.total(), 1100.0);
  // Half way through the change: 5 events of 100 (t = 6..10 s) and 5 of 10 (t = 11..15 s).
  RateWindow h(0, 10000);
  for (int64_t t = 1000; t <= 10000; t += 1000) h.add(t, 100);
  for (int64_t t = 11000; t <= 15000; t += 1000) h.add(t, 10);
  EXPECT_DOUBLE_EQ(h.per_second(15000), (5 * 100 + 5 * 10) / 10.0);
}

TEST(RateWindow, AnEventExactlyOneWindowOldIsOutAndAStallDecaysToZero) {
  RateWindow r(0, 10000);
  r.add(10000, 50);
  EXPECT_DOUBLE_EQ(r.per_second(19999), 5.0);
  EXPECT_DOUBLE_EQ(r.per_second(20000), 0.0);  // (10 s, 20 s] no longer holds t = 10 s
  EXPECT_DOUBLE_EQ(r.per_second(60000), 0.0);
  EXPECT_DOUBLE_EQ(r.total(), 50.0);
}

TEST(RateWindow, MeanDurationIsOverTheEventsInTheWindow) {
  RateWindow r(0, 10000);
  EXPECT_DOUBLE_EQ(r.mean_duration(0), 0.0);
  r.add(1000, 1, 30.0);
  r.add(2000, 1, 50.0);
  EXPECT_DOUBLE_EQ(r.mean_duration(2000), 40.0);
  r.add(11500, 1, 10.0);  // t = 1 s is out of (1.5 s, 11.5 s], t = 2 s still in
  EXPECT_DOUBLE_EQ(r.mean_duration(11500), 30.0);
  EXPECT_DOUBLE_EQ(r.per_second(11500), 0.2);
}

TEST(RateWindow, AnEarlierTimeCountsAsTheLatestAndABadWindowIsRefused) {
  RateWindow r(0, 10000);
  r.add(8000, 10);
  r.add(3000, 10);  // e.g. two threads reporting out of order: taken as at 8 s
  EXPECT_DOUBLE_EQ(r.per_second(17999), 2.0);
  EXPECT_DOUBLE_EQ(r.per_second(18000), 0.0);
  EXPECT_THROW(RateWindow(0, 0), std::invalid_argument);
  EXPECT_THROW(RateWindow(0, -5), std::invalid_argument);
}

}  // namespace
}  // namespace laof::io
