#include "coordinator/scheduler.h"

#include <gtest/gtest.h>

#include <map>
#include <stdexcept>

namespace laof::service {
namespace {

TEST(Scheduler, SpreadsByCapacityAndReassignsLostWorkers) {
  Scheduler s;
  s.add({0, 1, 2, 3, 4, 5});
  auto a = s.assign({{"b", 1}, {"a", 2}});
  // Capacity 2 takes twice the share of capacity 1.
  EXPECT_EQ(a["a"].size(), 4u);
  EXPECT_EQ(a["b"].size(), 2u);
  EXPECT_EQ(s.pending(), 0u);
  EXPECT_EQ(s.waiting_for(), (std::vector<std::string>{"a", "b"}));
  EXPECT_TRUE(s.complete(a["b"][0]));
  EXPECT_FALSE(s.complete(a["b"][0]));  // duplicate result
  EXPECT_FALSE(s.complete(99));         // unknown task
  const auto back = s.lost("b");
  EXPECT_EQ(back, std::vector<int64_t>{a["b"][1]});
  EXPECT_EQ(s.pending(), 1u);
  auto again = s.assign({{"a", 2}});
  EXPECT_EQ(again["a"], back);
  for (int64_t t : a["a"]) EXPECT_TRUE(s.complete(t));
  EXPECT_FALSE(s.idle());
  EXPECT_TRUE(s.complete(back[0]));
  EXPECT_TRUE(s.idle());
  EXPECT_EQ(s.done(), 6u);
}

TEST(Scheduler, NothingAssignedWithoutWorkers) {
  Scheduler s;
  s.add({0, 1});
  EXPECT_TRUE(s.assign({}).empty());
  EXPECT_EQ(s.pending(), 2u);
  EXPECT_TRUE(s.waiting_for().empty());
  s.add({1, 2});  // already pending: not duplicated
  EXPECT_EQ(s.pending(), 3u);
}

TEST(Scheduler, LateResultFromALostWorkerStillCounts) {
  Scheduler s;
  s.add({0});
  s.assign({{"a", 1}});
  s.lost("a");
  s.assign({{"b", 1}});
  EXPECT_TRUE(s.complete(0));   // a's result arrived after all
  EXPECT_FALSE(s.complete(0));  // b's duplicate is ignored
  EXPECT_TRUE(s.idle());
}

// Issue 14, defect 3: when sending to one worker fails, the workers after it are still sent
// their tasks (they used to stay in flight, unsent, until the step was late for ever), and the
// failed worker's tasks are pending again.
TEST(Scheduler, ASendFailureToOneWorkerDoesNotSkipTheOthers) {
  Scheduler s;
  s.add({0, 1, 2, 3, 4, 5});
  std::map<std::string, std::vector<int64_t>> sent;
  const auto failed = assign_and_send(s, {{"a", 1}, {"b", 1}, {"c", 1}},
                                      [&](const std::string& w, const std::vector<int64_t>& tasks) {
                                        if (w == "a")
                                          throw std::runtime_error("dds_write: timeout");
                                        sent[w] = tasks;
                                      });
  ASSERT_EQ(failed.size(), 1u);
  EXPECT_EQ(failed[0].worker, "a");
  EXPECT_EQ(failed[0].error, "dds_write: timeout");
  EXPECT_EQ(sent["b"].size(), 2u);
  EXPECT_EQ(sent["c"].size(), 2u);
  EXPECT_EQ(s.pending(), 2u);  // a's two tasks, for the next assignment
  EXPECT_EQ(s.waiting_for(), (std::vector<std::string>{"b", "c"}));
  const auto again = s.assign({{"b", 1}, {"c", 1}});
  EXPECT_EQ(again.at("b").size() + again.at("c").size(), 2u);
}

}  // namespace
}  // namespace laof::service
