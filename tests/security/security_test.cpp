// DDS Security end to end: a pool whose coordinator, workers and client each have their own
// identity (deploy/security/make-pki.sh), against participants without one, with one from an
// unrelated CA ("rogue"), and with a real identity used outside its role.
#include <signal.h>

#include <thread>

#include "pool.h"

namespace laof::security_testing {
namespace {

using namespace std::chrono_literals;
using service::JobState;

TEST(SecureService, AllowedPathTrainsAndMatchesTheReference) {
  const std::vector<std::string> ov = {"steps=12"};
  Pool p(true);
  p.start_coordinator();
  p.start_worker("w1");
  p.start_worker("w2");
  ASSERT_TRUE(p.wait_workers(2, 30s)) << p.log("coordinator");
  const std::string job = p.submit("tiny.textproto", ov);
  const service::JobStatusMsg st = p.wait_done(job);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(p.result_sha(job), reference_sha("tiny.textproto", ov));
  const CliRun w = p.cli({"workers"});
  EXPECT_TRUE(contains(w.out, "w1") && contains(w.out, "w2")) << w.out;
}

TEST(SecureService, ClientWithoutAValidCertificateCannotSubmit) {
  Pool p(true);
  p.start_coordinator();
  p.start_worker("w1");
  ASSERT_TRUE(p.wait_workers(1, 30s)) << p.log("coordinator");
  const std::string spec = std::string(LAOF_TEST_JOBS) + "/tiny.textproto";
  for (const char* role : {"plain", "rogue"}) {
    const CliRun r = p.cli({"submit", spec, "steps=3", "--json", "--timeout", "4"}, role);
    EXPECT_NE(r.rc, 0) << role << ": " << r.out;
    EXPECT_TRUE(contains(r.out, "no coordinator answered")) << role << ": " << r.out;
  }
  EXPECT_FALSE(contains(p.log("coordinator"), "accepted from")) << p.log("coordinator");
  // The pool's own client still gets through.
  const std::string job = p.submit("tiny.textproto", {"steps=3"});
  EXPECT_EQ(p.wait_done(job).state, JobState::kDone);
}

TEST(SecureService, RogueCannotJoinAsWorker) {
  Pool p(true);
  p.start_coordinator();
  p.start_worker("w1");
  ASSERT_TRUE(p.wait_workers(1, 30s)) << p.log("coordinator");
  p.start_worker("plainw", "plain");    // no security at all
  p.start_worker("roguew", "rogue");    // an identity from another CA, named like a worker
  p.start_worker("clientw", "client");  // the pool's client identity, outside its role
  // The client identity may not write worker status: the worker fails to start.
  EXPECT_NE(p.worker("clientw").wait(20s), -1) << p.log("clientw");
  EXPECT_TRUE(contains(p.log("clientw"), "Not Allowed By Security")) << p.log("clientw");
  std::this_thread::sleep_for(3s);  // several discovery rounds and heartbeats
  const std::string coord = p.log("coordinator");
  EXPECT_TRUE(contains(coord, "worker w1 joined")) << coord;
  for (const char* w : {"plainw", "roguew", "clientw"})
    EXPECT_FALSE(contains(coord, std::string("worker ") + w)) << coord;
  const CliRun ws = p.cli({"workers"});
  EXPECT_FALSE(contains(ws.out, "plainw") || contains(ws.out, "roguew")) << ws.out;
  // The rogue workers got no work: the job runs on w1 alone.
  const std::string job = p.submit("tiny.textproto", {"steps=4"});
  ASSERT_EQ(p.wait_done(job).state, JobState::kDone);
  const CliRun r = p.cli({"results", job, "--json"});
  EXPECT_TRUE(contains(r.out, "\"workers\":[\"w1\"]")) << r.out;
  EXPECT_FALSE(contains(p.log("roguew"), "task")) << p.log("roguew");
}

TEST(SecureService, RogueCannotReadPayloadsNorForgeStatus) {
  const std::vector<std::string> ov = {"steps=30"};
  Pool p(true);
  p.start_coordinator();
  p.start_worker("w1");
  ASSERT_TRUE(p.wait_workers(1, 30s)) << p.log("coordinator");
  // The job id is predictable (name-sequence): forge it before the job even exists.
  const std::string job_id = "tiny-1";
  std::vector<std::pair<std::string, sys::Child>> rogues;
  for (const char* role : {"plain", "rogue", "client"}) {
    rogues.emplace_back(std::string("listen-") + role,
                        p.rogue("listen", 12, job_id, role, std::string("listen-") + role));
    rogues.emplace_back(std::string("forge-") + role,
                        p.rogue("forge", 12, job_id, role, std::string("forge-") + role));
  }
  std::this_thread::sleep_for(2s);
  const std::string job = p.submit("tiny.textproto", ov);
  ASSERT_EQ(job, job_id);
  // Every status the pool's client sees is the coordinator's.
  const auto end = std::chrono::steady_clock::now() + 120s;
  service::JobStatusMsg st;
  while (std::chrono::steady_clock::now() < end) {
    p.session().poll();
    auto it = p.session().jobs().find(job);
    if (it != p.session().jobs().end()) {
      st = it->second;
      EXPECT_NE(st.message, "forged by rogue");
      ASSERT_LE(st.step, 30);
      if (st.state == JobState::kDone || st.state == JobState::kFailed) break;
    }
    std::this_thread::sleep_for(10ms);
  }
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(p.result_sha(job), reference_sha("tiny.textproto", ov));
  for (auto& [name, c] : rogues) EXPECT_EQ(c.wait(60s), 0) << name << ": " << p.log(name);
  // Without a pool identity nothing of the pool matches: no payloads (params, assignments),
  // no log lines, and the forgeries reach no reader but the rogue twin of the same
  // configuration (its listener), never the coordinator or the pool's client.
  for (const char* role : {"plain", "rogue"}) {
    const std::string l = p.log(std::string("listen-") + role);
    for (const char* t : {"laof_params", "laof_assign", "laof_log", "laof_submit"})
      EXPECT_TRUE(contains(l, std::string("received ") + t + " 0\n")) << role << ": " << l;
    const std::string f = p.log(std::string("forge-") + role);
    for (const char* t : {"laof_job_status", "laof_job_result", "laof_worker_status",
                          "laof_worker_admission", "laof_shard_result"}) {
      const size_t at = f.find(std::string("wrote ") + t + " ");
      ASSERT_NE(at, std::string::npos) << role << ": " << f;
      const std::string line = f.substr(at, f.find('\n', at) - at);
      EXPECT_TRUE(contains(line, " matched 0") || contains(line, " matched 1"))
          << role << ": " << line;
    }
  }
  // The client identity may read what clients read, and nothing else.
  const std::string l = p.log("listen-client");
  for (const char* t : {"laof_params", "laof_assign", "laof_shard_result", "laof_submit"})
    EXPECT_TRUE(contains(l, std::string("denied ") + t + " reader")) << l;
  EXPECT_FALSE(contains(l, "received laof_job_status 0\n")) << l;
  const std::string f = p.log("forge-client");
  for (const char* t : {"laof_job_status", "laof_job_result", "laof_worker_status",
                        "laof_worker_admission", "laof_shard_result"})
    EXPECT_TRUE(contains(f, std::string("denied ") + t + " writer")) << f;
  EXPECT_FALSE(contains(p.log("coordinator"), "worker rogue")) << p.log("coordinator");
}

}  // namespace
}  // namespace laof::security_testing
