// The sharded reduction (issue 14: reduce_ranges > 1): the coordinator out of the data path,
// the ranges' owners reducing and stepping them. The final parameters are those of `laof
// train` with the same spec for any worker count (so any owner count and placement), also when
// an owner is killed mid-job (the job rolls back to its last checkpoint and gives the ranges
// out again), and the coordinator receives no gradients.
#include <signal.h>

#include <thread>

#include "cluster.h"

namespace laof::service::testing {
namespace {

using namespace std::chrono_literals;

double number(const std::string& json, const char* key) {
  return std::stod("0" + json_field(json, key));
}

// A coordinator and workers w1, w2 running tiny.textproto with `ov` until its step `step`.
std::string run_to_step(Cluster& c, const std::vector<std::string>& ov, int64_t step) {
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2");
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", ov);
  c.wait_job(
      job,
      [step](const JobStatusMsg& s) {
        return (s.state == JobState::kRunning && s.step >= step) || terminal(s.state);
      },
      60s);
  return job;
}

TEST(ShardedReduction, BitwiseTheTrainerForAnyWorkerCountAndTheCoordinatorGetsNoGradients) {
  const std::vector<std::string> ov = {"steps=12", "micro_shards=6", "batch_size=12",
                                       "reduce_ranges=5", "checkpoint_every=4"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  c.start_coordinator();
  for (int n = 1; n <= 3; ++n) {
    c.start_worker("w" + std::to_string(n), n == 3 ? 1 : 2);  // 1, 2 and 3 owners
    c.wait_workers(static_cast<size_t>(n));
    const std::string job = c.submit("tiny.textproto", ov);
    const JobStatusMsg st = c.wait_done(job);
    ASSERT_EQ(st.state, JobState::kDone) << st.message << "\n" << c.log("coordinator");
    const CliResult r = c.cli({"results", job, "--json"});
    EXPECT_EQ(json_field(r.out, "params_sha256"), expect) << n << " workers: " << r.out;
    // Per step the star would read 6 shards' gradients (6 x param_floats floats) here; now
    // only statistics, plus the owners' states at steps 4, 8 and 12 (3 x 3 x param_floats).
    const double p4 = 4 * number(r.out, "param_floats");
    ASSERT_GT(p4, 0.0) << r.out;
    EXPECT_LT(number(r.out, "coordinator_bytes_in"), 12 * p4) << r.out;
    EXPECT_GT(number(r.out, "coordinator_bytes_in"), 9 * p4) << r.out;
    // Range r to worker r % n in id order.
    const char* owners[] = {"", R"(["w1","w1","w1","w1","w1"])", R"(["w1","w2","w1","w2","w1"])",
                            R"(["w1","w2","w3","w1","w2"])"};
    EXPECT_EQ(json_field(r.out, "range_owners"), owners[n]) << r.out;
    EXPECT_EQ(json_field(r.out, "rollbacks"), "0") << r.out;
  }
}

TEST(ShardedReduction, AKilledOwnerRollsTheJobBackWithTheSameBits) {
  const std::vector<std::string> ov = {"steps=120", "reduce_ranges=4", "checkpoint_every=10"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  const std::string job = run_to_step(c, ov, 15);
  c.worker("w2").signal(SIGKILL);  // it owns ranges 1 and 3
  const JobStatusMsg st = c.wait_done(job);
  ASSERT_EQ(st.state, JobState::kDone) << st.message << "\n" << c.log("coordinator");
  EXPECT_EQ(c.result_sha(job), expect);
  const CliResult r = c.cli({"results", job, "--json"});
  EXPECT_EQ(json_field(r.out, "rollbacks"), "1") << r.out;
  EXPECT_EQ(json_field(r.out, "range_owners"), R"(["w1","w1","w1","w1"])") << r.out;
  EXPECT_NE(c.log("coordinator").find("it owned ranges of the parameters: rolling back"),
            std::string::npos)
      << c.log("coordinator");
}

// The coordinator holds the ranges' states only as of the last checkpoint: killed and
// restarted, it resumes there and gives the ranges out again (the owners of the old process's
// epoch drop theirs); the bits are the uninterrupted run's.
TEST(ShardedReduction, ACoordinatorKilledAndRestartedResumesWithTheSameBits) {
  const std::vector<std::string> ov = {"steps=100", "reduce_ranges=3", "checkpoint_every=10"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  const std::string job = run_to_step(c, ov, 25);
  c.coordinator().signal(SIGKILL);
  ASSERT_GE(c.coordinator().wait(5s), 0);
  c.start_coordinator();
  const JobStatusMsg st = c.wait_done(job);
  ASSERT_EQ(st.state, JobState::kDone) << st.message << "\n" << c.log("coordinator");
  const CliResult r = c.cli({"results", job, "--json"});
  EXPECT_EQ(json_field(r.out, "params_sha256"), expect) << r.out;
  const std::string resumed = json_field(r.out, "resumed_from");
  EXPECT_FALSE(resumed.empty() || resumed == "0") << r.out;
}

}  // namespace
}  // namespace laof::service::testing
