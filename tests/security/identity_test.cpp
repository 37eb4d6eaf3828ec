// Per-id identities (issue 14): one certificate per worker and per client
// (make-pki.sh --workers w1,w2 --clients alice,bob), each granted only its own partitions,
// and a coordinator that counts a sample only from the writer whose partition names the id it
// claims (--bind-ids, transport/origin.h). A worker's identity cannot report results or status
// as another worker, a client's identity cannot cancel another client's job.
#include <functional>
#include <thread>

#include "pool.h"

namespace laof::security_testing {
namespace {

using namespace std::chrono_literals;
using service::JobState;

bool running(const service::JobStatusMsg& s) {
  return s.state == JobState::kRunning || service::terminal(s.state);
}

// Polls the job until pred(status) or the deadline; returns the last status seen.
service::JobStatusMsg wait_job(Pool& p, const std::string& job,
                               const std::function<bool(const service::JobStatusMsg&)>& pred,
                               std::chrono::seconds deadline) {
  const auto end = std::chrono::steady_clock::now() + deadline;
  service::JobStatusMsg st;
  while (std::chrono::steady_clock::now() < end) {
    p.session().poll();
    if (auto it = p.session().jobs().find(job); it != p.session().jobs().end()) {
      st = it->second;
      if (pred(st)) break;
    }
    std::this_thread::sleep_for(20ms);
  }
  return st;
}

TEST(SecureIdentities, AWorkersIdentityCannotReportResultsOrStatusAsAnotherWorker) {
  const std::vector<std::string> ov = {"steps=30"};
  Pool p(true);
  p.start_coordinator({"--bind-ids"});
  p.start_worker("w1", "worker-w1");
  p.start_worker("w2", "worker-w2");
  ASSERT_TRUE(p.wait_workers(2, 30s)) << p.log("coordinator");
  const std::string job = "tiny-1";  // predictable: forged from before the job exists
  // w2's identity, in its own partitions, claims to be w1: "w1 is stopping", "w1's task
  // failed", and cancels as w1. In w1's partitions it may not write at all, nor in the
  // shared ones (the role-based forger's).
  sys::Child as_w1 = p.rogue("impersonate", 10, job, "worker-w2", "impersonate-w1",
                             {"--as", "w2", "--claim", "w1"});
  sys::Child in_w1 = p.rogue("impersonate", 4, job, "worker-w2", "in-w1-partition",
                             {"--as", "w1", "--claim", "w1"});
  sys::Child shared = p.rogue("forge", 4, job, "worker-w2", "forge-w2");
  // Its own partition and w1's on one writer: denied by access control that requires every
  // partition granted, else refused by the coordinator (the writer names two ids).
  sys::Child both = p.rogue("impersonate", 4, job, "worker-w2", "in-both-partitions",
                            {"--as", "w2,w1", "--claim", "w1"});
  std::this_thread::sleep_for(1s);
  const CliRun sub = p.cli({"submit", std::string(LAOF_TEST_JOBS) + "/tiny.textproto", ov[0],
                            "--client", "alice", "--json"},
                           "client-alice");
  ASSERT_EQ(json_field(sub.out, "job"), job) << sub.out;
  const service::JobStatusMsg st = p.wait_done(job);
  ASSERT_EQ(st.state, JobState::kDone) << st.message << "\n" << p.log("coordinator");
  EXPECT_EQ(p.result_sha(job), reference_sha("tiny.textproto", ov));
  EXPECT_EQ(as_w1.wait(60s), 0) << p.log("impersonate-w1");
  EXPECT_EQ(in_w1.wait(60s), 0) << p.log("in-w1-partition");
  EXPECT_EQ(shared.wait(60s), 0) << p.log("forge-w2");
  EXPECT_EQ(both.wait(60s), 0) << p.log("in-both-partitions");
  const std::string coord = p.log("coordinator");
  // The forgeries reached the coordinator and were refused, none counted.
  const std::string forged = p.log("impersonate-w1");
  EXPECT_TRUE(contains(forged, "wrote laof_worker_status")) << forged;
  EXPECT_TRUE(contains(forged, "wrote laof_shard_result")) << forged;
  EXPECT_TRUE(contains(coord, "ignoring a worker status")) << coord;
  EXPECT_TRUE(contains(coord, "ignoring a result chunk")) << coord;
  EXPECT_TRUE(contains(coord, "it claims 'w1' but was written in the partition of 'w2'")) << coord;
  EXPECT_FALSE(contains(coord, "worker w1 stopping")) << coord;
  EXPECT_FALSE(contains(coord, "worker w1 lost")) << coord;  // its writer's dispose at exit
  EXPECT_FALSE(contains(coord, "forged failure")) << coord;
  EXPECT_FALSE(contains(coord, "cancelled by")) << coord;
  // Another's partitions and the shared ones are closed to w2's identity.
  const std::string in = p.log("in-w1-partition");
  for (const char* t : {"laof_worker_status", "laof_shard_result", "laof_cancel"})
    EXPECT_TRUE(contains(in, std::string("denied ") + t + " writer")) << in;
  const std::string b = p.log("in-both-partitions");
  EXPECT_TRUE(contains(b, "denied laof_worker_status writer") ||
              contains(coord, "its writer names several ids (w2, w1)") ||
              contains(coord, "its writer names several ids (w1, w2)"))
      << b << coord;
  const std::string f = p.log("forge-w2");
  for (const char* t : {"laof_worker_status", "laof_shard_result", "laof_job_status"})
    EXPECT_TRUE(contains(f, std::string("denied ") + t + " writer")) << f;
}

// The sharded reduction's topics under per-id grants (make-pki.sh: a worker publishes its
// ranges' parameters in "NS.peer.<id>" and gradient slices in "NS.w.*", reads slices in its own
// "NS.w.<id>" and parameters in "NS.peer.*"): the job runs between the two identities and ends
// with `laof train`'s bits.
TEST(SecureIdentities, AShardedReductionRunsBetweenPerWorkerIdentities) {
  const std::vector<std::string> ov = {"steps=12", "reduce_ranges=4", "checkpoint_every=4"};
  Pool p(true);
  p.start_coordinator({"--bind-ids"});
  p.start_worker("w1", "worker-w1");
  p.start_worker("w2", "worker-w2");
  ASSERT_TRUE(p.wait_workers(2, 30s)) << p.log("coordinator");
  const CliRun sub = p.cli({"submit", std::string(LAOF_TEST_JOBS) + "/tiny.textproto", ov[0], ov[1],
                            ov[2], "--client", "alice", "--json"},
                           "client-alice");
  const std::string job = json_field(sub.out, "job");
  ASSERT_FALSE(job.empty()) << sub.out;
  const service::JobStatusMsg st = p.wait_done(job);
  ASSERT_EQ(st.state, JobState::kDone) << st.message << "\n" << p.log("coordinator");
  EXPECT_EQ(p.result_sha(job), reference_sha("tiny.textproto", ov));
  EXPECT_FALSE(contains(p.log("w1"), "denied")) << p.log("w1");
  EXPECT_FALSE(contains(p.log("w2"), "denied")) << p.log("w2");
}

TEST(SecureIdentities, OnlyTheOwnersIdentityCancelsItsJob) {
  Pool p(true);
  p.start_coordinator({"--bind-ids"});
  p.start_worker("w1", "worker-w1");
  ASSERT_TRUE(p.wait_workers(1, 30s)) << p.log("coordinator");
  const CliRun sub = p.cli({"submit", std::string(LAOF_TEST_JOBS) + "/tiny.textproto",
                            "steps=100000", "--client", "alice", "--json"},
                           "client-alice");
  const std::string job = json_field(sub.out, "job");
  ASSERT_FALSE(job.empty()) << sub.out;
  EXPECT_EQ(json_field(sub.out, "owner"), "alice") << sub.out;
  ASSERT_EQ(wait_job(p, job, running, 60s).state, JobState::kRunning);

  // bob as himself: refused by the owner check.
  const CliRun bob = p.cli({"cancel", job, "--client", "bob"}, "client-bob");
  EXPECT_EQ(bob.rc, 1) << bob.out;
  EXPECT_TRUE(contains(bob.out, "cancel from 'bob' refused")) << bob.out;
  // bob's identity claiming alice: DDS Security denies the writer in alice's partition...
  const CliRun as_alice = p.cli({"cancel", job, "--client", "alice"}, "client-bob");
  EXPECT_NE(as_alice.rc, 0) << as_alice.out;
  EXPECT_TRUE(contains(as_alice.out, "Not Allowed By Security")) << as_alice.out;
  // ...and a cancel claiming alice from bob's own partition is ignored by the coordinator.
  sys::Child forged = p.rogue("impersonate", 3, job, "client-bob", "impersonate-alice",
                              {"--as", "bob", "--claim", "alice"});
  EXPECT_EQ(forged.wait(60s), 0) << p.log("impersonate-alice");
  EXPECT_TRUE(contains(p.log("impersonate-alice"), "wrote laof_cancel"))
      << p.log("impersonate-alice");
  const std::string coord = p.log("coordinator");
  EXPECT_TRUE(contains(coord, "ignoring a cancel")) << coord;
  EXPECT_TRUE(contains(coord, "it claims 'alice' but was written in the partition of 'bob'"))
      << coord;
  EXPECT_EQ(wait_job(p, job, running, 5s).state, JobState::kRunning);

  // alice cancels her job.
  const CliRun alice = p.cli({"cancel", job, "--client", "alice"}, "client-alice");
  EXPECT_EQ(alice.rc, 0) << alice.out;
  const service::JobStatusMsg st = p.wait_done(job);
  EXPECT_EQ(st.state, JobState::kCancelled);
  EXPECT_EQ(st.message, "cancelled by 'alice'");
}

}  // namespace
}  // namespace laof::security_testing
