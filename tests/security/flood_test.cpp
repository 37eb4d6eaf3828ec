// Limits: a participant without any identity (the pool runs without DDS Security, as it does
// on a trusted network) floods the coordinator with malformed and oversized samples of every
// type it reads while a job runs. The coordinator must drop them all (checked before any
// allocation from their sizes), stay up, finish the job with the undisturbed result, and take
// the next job.
#include <thread>

#include "pool.h"

namespace laof::security_testing {
namespace {

using namespace std::chrono_literals;
using service::JobState;

TEST(Limits, CoordinatorSurvivesAFloodOfMalformedSamplesAndCompletesTheJob) {
  const std::vector<std::string> ov = {"steps=30"};
  Pool p(false);
  p.start_coordinator();
  p.start_worker("w1");
  p.start_worker("w2");
  ASSERT_TRUE(p.wait_workers(2, 30s)) << p.log("coordinator");
  sys::Child flood = p.rogue("flood", 10, "tiny-1", "plain", "flood");
  std::this_thread::sleep_for(1s);
  const std::string job = p.submit("tiny.textproto", ov);
  ASSERT_EQ(job, "tiny-1");  // no malformed submission became a job
  const service::JobStatusMsg st = p.wait_done(job, 180s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message << "\n" << p.log("coordinator");
  EXPECT_EQ(flood.wait(60s), 0) << p.log("flood");
  const std::string fl = p.log("flood");
  EXPECT_TRUE(contains(fl, "wrote laof_shard_result")) << fl;
  EXPECT_TRUE(p.coordinator().running()) << p.log("coordinator");
  EXPECT_EQ(p.result_sha(job), reference_sha("tiny.textproto", ov));
  const std::string coord = p.log("coordinator");
  EXPECT_TRUE(contains(coord, "ignoring submission")) << coord;
  EXPECT_TRUE(contains(coord, "ignoring worker status")) << coord;
  EXPECT_FALSE(contains(coord, "worker flood-w joined")) << coord;
  // Still serving: the next job runs too.
  const std::string next = p.submit("tiny.textproto", {"steps=3"});
  EXPECT_EQ(p.wait_done(next).state, JobState::kDone);
  std::printf("flood: %s", fl.c_str());
}

}  // namespace
}  // namespace laof::security_testing
