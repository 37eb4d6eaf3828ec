// Issue 14: no message stops the coordinator, no step stalls forever, one broken host does not
// fail a job. Coordinator + workers + the `laof` client on loopback, each test bounded in time.
#include <signal.h>

#include <thread>

#include "cluster.h"
#include "coordinator/journal.h"
#include "io/files.h"
#include "jobs/job_spec.h"

namespace laof::service::testing {
namespace {

using namespace std::chrono_literals;

bool running_at_least(const JobStatusMsg& s, int64_t step) {
  return (s.state == JobState::kRunning && s.step >= step) || s.state == JobState::kDone ||
         s.state == JobState::kFailed;
}

// Defect 2: a submission whose dataset_dir holds a newline was accepted, then the coordinator
// exited with "journal record contains a newline" when it journalled the job's failure, and
// again on every restart with the same --state. A cancelling client's name with a newline took
// the same path. Now: the job fails with its reason, the coordinator keeps serving, a normal
// job completes, and a restart on the same state replays the journal. (Only a job's owner may
// cancel it: the job is submitted under that name too, so its owner record holds the newlines.)
TEST(Robustness, NewlinesInASubmissionOrACancelDoNotStopTheCoordinator) {
  Cluster c;
  c.start_coordinator();
  c.start_worker("w1");
  c.wait_workers(1);
  const std::string odd = c.dir() + "/a\nb";
  const std::string bad = c.submit("fish16-train.textproto", {"data.dataset_dir=" + odd});
  ASSERT_FALSE(bad.empty());
  const JobStatusMsg st = c.wait_done(bad, 60s);
  EXPECT_EQ(st.state, JobState::kFailed) << st.message;
  EXPECT_NE(st.message.find("cannot start"), std::string::npos) << st.message;
  ASSERT_TRUE(c.coordinator().running()) << c.log("coordinator");

  const std::string evil = "evil\nstate done\n";
  proto::JobSpec spec =
      jobs::parse_spec(io::read_file(std::string(LAOF_TEST_JOBS) + "/tiny.textproto"));
  jobs::apply_overrides(spec, {"steps=100000"});
  ASSERT_TRUE(c.session().wait_coordinator(10s));
  const std::string endless =
      c.session()
          .submit_and_wait_ack(SubmitMsg{"endless-1", evil, jobs::spec_text(spec)}, 10s)
          .job_id;
  c.wait_job(
      endless, [](const JobStatusMsg& s) { return running_at_least(s, 1); }, 60s);
  c.session().cancel(CancelMsg{endless, evil});
  const JobStatusMsg cancelled = c.wait_done(endless, 30s);
  EXPECT_EQ(cancelled.state, JobState::kCancelled);
  EXPECT_EQ(cancelled.message, "cancelled by 'evil\nstate done\n'");
  ASSERT_TRUE(c.coordinator().running()) << c.log("coordinator");

  const std::vector<std::string> ov = {"steps=8"};
  const std::string good = c.submit("tiny.textproto", ov);
  ASSERT_EQ(c.wait_done(good).state, JobState::kDone);
  EXPECT_EQ(c.result_sha(good), reference_sha("tiny.textproto", ov));

  // The same state again: the journals with those records replay, nothing is skipped.
  c.coordinator().signal(SIGTERM);
  ASSERT_EQ(c.coordinator().wait(10s), 0) << c.log("coordinator");
  c.start_coordinator();
  std::this_thread::sleep_for(2s);
  ASSERT_TRUE(c.coordinator().running()) << c.log("coordinator");
  const JournalState js = replay_journal_file(c.dir() + "/state/jobs/" + endless + "/journal.log");
  EXPECT_EQ(js.state, JobState::kCancelled);
  EXPECT_EQ(js.message, "cancelled by 'evil\nstate done\n'");
  EXPECT_EQ(js.owner, evil);
  const JournalState jb = replay_journal_file(c.dir() + "/state/jobs/" + bad + "/journal.log");
  EXPECT_EQ(jb.state, JobState::kFailed);
  EXPECT_NE(jb.message.find(odd), std::string::npos) << jb.message;
  EXPECT_TRUE(jb.skipped.empty());
  const std::string again = c.submit("tiny.textproto", ov);
  ASSERT_EQ(c.wait_done(again).state, JobState::kDone);
  EXPECT_EQ(c.result_sha(again), reference_sha("tiny.textproto", ov));
  EXPECT_EQ(c.wait_done(bad, 10s).state, JobState::kFailed);
}

// Defect 3: a worker whose compute hangs keeps heartbeating, so it is never lost; its tasks
// used to stay with it for good (the step was only reported late). Past the step timeout they
// go to another worker, the late one is named and gets no more tasks of the job.
TEST(Robustness, TasksOfAHungWorkerAreReassignedPastTheStepTimeout) {
  const std::vector<std::string> ov = {"steps=10"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  c.start_coordinator({"--step-timeout", "1"});
  c.start_worker("w1");
  c.start_worker("w2", 2, {"LAOF_TEST_FAULT=hang"});
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", ov);
  const JobStatusMsg st = c.wait_done(job, 90s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(c.result_sha(job), expect);
  const std::string log = c.log("coordinator");
  EXPECT_NE(log.find("worker w2 is late"), std::string::npos) << log;
  EXPECT_NE(log.find("reassigning"), std::string::npos) << log;
}

// Defect 3: a worker dropped an assignment whose parameters never arrived (after 60 s) without
// telling anyone; the step then waited for it for ever. It now reports the drop and the
// coordinator sends the tasks elsewhere (the step timeout is far off: the report does it).
TEST(Robustness, ADroppedAssignmentIsReportedAndItsTasksRunElsewhere) {
  const std::vector<std::string> ov = {"steps=6"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  c.start_coordinator({"--step-timeout", "600"});
  c.start_worker("w1");
  c.start_worker("w2", 2, {"LAOF_TEST_FAULT=no_params"}, {"--params-timeout", "0.5"});
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", ov);
  const JobStatusMsg st = c.wait_done(job, 60s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(c.result_sha(job), expect);
  EXPECT_NE(c.log("w2").find("assignment dropped"), std::string::npos) << c.log("w2");
  EXPECT_NE(c.log("coordinator").find("w2"), std::string::npos) << c.log("coordinator");
}

// Defect 4: three task errors failed the whole job even when they all came from one broken
// host. A worker that keeps failing the job's tasks is drained (named in the log and the
// job's status) and the job completes on the healthy one with the reference result; the
// worker's error texts end in a newline, as OpenCV's do (defect 2's journal path).
TEST(Robustness, AWorkerThatFailsEveryTaskIsDrainedAndTheJobCompletesElsewhere) {
  const std::vector<std::string> ov = {"steps=12"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2", 2, {"LAOF_TEST_FAULT=fail"});
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", ov);
  const JobStatusMsg st = c.wait_done(job, 90s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(c.result_sha(job), expect);
  const std::string log = c.log("coordinator");
  EXPECT_NE(log.find("worker w2 drained"), std::string::npos) << log;
  const CliResult r = c.cli({"results", job, "--json"});
  EXPECT_NE(r.out.find("\"drained\":[\"w2\"]"), std::string::npos) << r.out;
  ASSERT_TRUE(c.coordinator().running());
}

// Defect 4: when the errors come from every worker, the job still fails, naming them.
TEST(Robustness, AJobFailsWhenEveryWorkerFailsItsTasks) {
  const std::vector<std::string> ov = {"steps=12"};
  Cluster bad;
  bad.start_coordinator();
  bad.start_worker("w1", 2, {"LAOF_TEST_FAULT=fail"});
  bad.start_worker("w2", 2, {"LAOF_TEST_FAULT=fail"});
  bad.wait_workers(2);
  const std::string doomed = bad.submit("tiny.textproto", ov);
  const JobStatusMsg f = bad.wait_done(doomed, 60s);
  EXPECT_EQ(f.state, JobState::kFailed);
  EXPECT_NE(f.message.find("w1"), std::string::npos) << f.message;
  EXPECT_NE(f.message.find("w2"), std::string::npos) << f.message;
  EXPECT_NE(f.message.find("injected failure"), std::string::npos) << f.message;
  ASSERT_TRUE(bad.coordinator().running());
}

// Commit 3426589: handling a step's last result chunk (with a large model: the reduction, the
// optimizer step and the next step's parameter sends) kept the coordinator's loop busy past
// the worker timeout, and tick() then lost live workers from a last_seen older than the
// heartbeats already waiting in the reader; they rejoined and their tasks were sent again.
// Here the test hook makes that handling sleep longer than the worker timeout while the
// workers heartbeat every second: none may be lost, and the result is the reference.
TEST(Robustness, ACoordinatorBusyPastTheWorkerTimeoutLosesNoWorkerThatHeartbeats) {
  const std::vector<std::string> ov = {"steps=3"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  c.start_coordinator({"--worker-timeout", "3"},
                      {"LAOF_TEST_COORDINATOR_FAULT=slow_last_result:4500"});
  c.start_worker("w1");
  c.start_worker("w2");
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", ov);
  const JobStatusMsg st = c.wait_done(job, 90s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(c.result_sha(job), expect);
  const std::string log = c.log("coordinator");
  EXPECT_NE(log.find("test fault injection"), std::string::npos) << log;  // the hook was on
  EXPECT_EQ(log.find("sent no heartbeat within the worker timeout"), std::string::npos) << log;
}

// Found by the fault soak (deploy/soak.sh): a worker killed (-9) and restarted at once under
// the same name announces itself before its old process's lease ends, so its status instance
// never stopped being alive and the coordinator did not lose it; the tasks the old process
// held stayed assigned until the step timeout. The new process's pid now tells the restart.
TEST(Robustness, TasksOfAWorkerRestartedUnderItsNameAreReassignedAtOnce) {
  const std::vector<std::string> ov = {"steps=60"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  c.start_coordinator({"--step-timeout", "600"});
  c.start_worker("w1");
  c.start_worker("w2");
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", ov);
  c.wait_job(
      job, [](const JobStatusMsg& s) { return running_at_least(s, 3); }, 60s);
  c.worker("w2").signal(SIGKILL);
  ASSERT_NE(c.worker("w2").wait(10s), -1);
  c.start_worker("w2");
  const JobStatusMsg st = c.wait_done(job, 60s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message << "\n" << c.log("coordinator");
  EXPECT_EQ(c.result_sha(job), expect);
}

}  // namespace
}  // namespace laof::service::testing
