// Issue 14, defect 5 "mixed hosts": a worker whose numerics fingerprint is not the pool's gets
// no tasks, is named with the reason (coordinator log, `laof workers`, the job's status while
// nothing can run), and the job's result is the reference bits, computed by the others.
//
// The compute code has no runtime switch that changes its bits (kernels are chosen at compile
// time; results do not depend on threads), so the odd worker is made with the test-only hook
// LAOF_TEST_FINGERPRINT_SALT (jobs/numerics_fingerprint.h): its fingerprint stands for that
// of another CPU or build. Before the fix every worker got tasks ("workers":["w1","w2"]).
#include <sstream>

#include "cluster.h"
#include "jobs/numerics_fingerprint.h"

namespace laof::service::testing {
namespace {

using namespace std::chrono_literals;

const std::vector<std::string> kOddHost = {"LAOF_TEST_FINGERPRINT_SALT=1"};

size_t count(const std::string& text, const std::string& needle) {
  size_t n = 0;
  for (size_t p = text.find(needle); p != std::string::npos; p = text.find(needle, p + 1)) ++n;
  return n;
}

// The line of `laof workers` that starts with the worker's id.
std::string workers_line(const std::string& out, const std::string& id) {
  std::istringstream in(out);
  for (std::string line; std::getline(in, line);)
    if (line.rfind(id + " ", 0) == 0) return line;
  return "";
}

TEST(WorkerAdmission, AWorkerWithAnotherFingerprintIsRefusedAndTheJobRunsOnTheOthers) {
  const std::vector<std::string> ov = {"steps=6"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  const std::string mine = jobs::numerics_fingerprint(0), odd = jobs::numerics_fingerprint(1);
  ASSERT_NE(mine, odd);
  Cluster c;
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2", 2, kOddHost);
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", ov);
  const JobStatusMsg st = c.wait_done(job, 90s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(c.result_sha(job), expect);
  const CliResult r = c.cli({"results", job, "--json"});
  EXPECT_NE(r.out.find("\"workers\":[\"w1\"]"), std::string::npos) << r.out;

  // The reference is the coordinator's own fingerprint; w2 is refused once, with both.
  const std::string log = c.log("coordinator");
  EXPECT_NE(log.find("numerics fingerprint " + mine + " (this build"), std::string::npos) << log;
  EXPECT_EQ(count(log, "worker w2 refused"), 1u) << log;
  EXPECT_NE(log.find("numerics fingerprint " + odd + " is not the pool's " + mine),
            std::string::npos)
      << log;
  EXPECT_EQ(count(log, "worker w1 refused"), 0u) << log;
  EXPECT_NE(c.log("w2").find("LAOF_TEST_FINGERPRINT_SALT=1 is active"), std::string::npos);

  const CliResult w = c.cli({"workers"});
  ASSERT_EQ(w.rc, 0) << w.out;
  EXPECT_NE(workers_line(w.out, "w1").find(" yes "), std::string::npos) << w.out;
  EXPECT_NE(workers_line(w.out, "w1").find(mine.substr(0, 16)), std::string::npos) << w.out;
  EXPECT_NE(workers_line(w.out, "w2").find(" refused "), std::string::npos) << w.out;
  EXPECT_NE(w.out.find("refused w2: numerics fingerprint " + odd), std::string::npos) << w.out;
  const CliResult wj = c.cli({"workers", "--json"});
  EXPECT_NE(wj.out.find("\"numerics_fingerprint\":\"" + odd + "\",\"admitted\":false"),
            std::string::npos)
      << wj.out;
  EXPECT_NE(wj.out.find("\"numerics_fingerprint\":\"" + mine + "\",\"admitted\":true"),
            std::string::npos)
      << wj.out;
}

// No admitted worker: the job does not fail or hang unseen; it waits like a job without
// workers, its status naming the refused worker and why, and runs once a match joins.
TEST(WorkerAdmission, AJobWithOnlyRefusedWorkersWaitsSayingWhyUntilOneIsAdmitted) {
  const std::vector<std::string> ov = {"steps=4"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  c.start_coordinator({"--step-timeout", "2"});
  c.start_worker("w2", 2, kOddHost);
  c.wait_workers(1);
  const std::string job = c.submit("tiny.textproto", ov);
  const JobStatusMsg waiting = c.wait_job(
      job, [](const JobStatusMsg& s) { return s.message.find("refused") != std::string::npos; },
      30s);
  EXPECT_EQ(waiting.state, JobState::kRunning);
  EXPECT_EQ(waiting.step, 0);
  EXPECT_NE(waiting.message.find("waiting for workers: none admitted; refused: w2 (numerics "
                                 "fingerprint " +
                                 jobs::numerics_fingerprint(1)),
            std::string::npos)
      << waiting.message;
  // Past the step timeout the late report says the same.
  const JobStatusMsg late = c.wait_job(
      job, [](const JobStatusMsg& s) { return s.message.find("late") != std::string::npos; }, 30s);
  EXPECT_NE(late.message.find("none admitted; refused: w2"), std::string::npos) << late.message;
  c.start_worker("w1");
  const JobStatusMsg st = c.wait_done(job, 90s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(c.result_sha(job), expect);
  const CliResult r = c.cli({"results", job, "--json"});
  EXPECT_NE(r.out.find("\"workers\":[\"w1\"]"), std::string::npos) << r.out;
}

// The operator chooses the reference: a fingerprint given on the command line admits the
// workers that announce it (here the odd one; the coordinator's own build is refused).
TEST(WorkerAdmission, AFingerprintGivenOnTheCommandLineIsTheReference) {
  Cluster c;
  c.start_coordinator({"--numerics-fingerprint", jobs::numerics_fingerprint(1)});
  c.start_worker("w1");
  c.start_worker("w2", 2, kOddHost);
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", {"steps=4"});
  ASSERT_EQ(c.wait_done(job, 90s).state, JobState::kDone);
  const CliResult r = c.cli({"results", job, "--json"});
  EXPECT_NE(r.out.find("\"workers\":[\"w2\"]"), std::string::npos) << r.out;
  EXPECT_EQ(count(c.log("coordinator"), "worker w1 refused"), 1u) << c.log("coordinator");
}

// "any" admits every worker (a pool the operator vouches for).
TEST(WorkerAdmission, AnyAdmitsEveryWorker) {
  const std::vector<std::string> ov = {"steps=4"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  c.start_coordinator({"--numerics-fingerprint", "any"});
  c.start_worker("w1");
  c.start_worker("w2", 2, kOddHost);
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", ov);
  ASSERT_EQ(c.wait_done(job, 90s).state, JobState::kDone);
  EXPECT_EQ(c.result_sha(job), expect);
  const CliResult r = c.cli({"results", job, "--json"});
  EXPECT_NE(r.out.find("\"workers\":[\"w1\",\"w2\"]"), std::string::npos) << r.out;
  EXPECT_EQ(count(c.log("coordinator"), "refused"), 0u) << c.log("coordinator");
}

}  // namespace
}  // namespace laof::service::testing
