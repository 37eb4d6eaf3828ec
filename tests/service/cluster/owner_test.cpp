// The job's owner: the submitting client's id is recorded, shown in the status, and only it
// or a coordinator --admin id may cancel the job (issue 14). Without DDS Security the ids are
// claims (tests/security checks them against per-client identities).
#include <thread>

#include "cluster.h"
#include "io/files.h"

namespace laof::service::testing {
namespace {

using namespace std::chrono_literals;

bool running(const JobStatusMsg& s) {
  return s.state == JobState::kRunning || terminal(s.state);
}

TEST(Cluster, OnlyTheOwnerOrAnAdminCancelsAJob) {
  Cluster c;
  c.start_coordinator({"--admin", "root@ops", "--max-jobs", "2"});
  c.start_worker("w1");
  const std::string a = c.submit("tiny.textproto", {"steps=100000", "--client", "alice"});
  const std::string b = c.submit("tiny.textproto", {"steps=100000", "--client", "alice"});
  EXPECT_EQ(c.wait_job(a, running, 60s).owner, "alice");
  const CliResult status = c.cli({"status", a, "--json"});
  EXPECT_EQ(json_field(status.out, "owner"), "alice") << status.out;

  // bob is refused: the cancel fails with the reason, the job runs on, the coordinator says so.
  const CliResult bob = c.cli({"cancel", a, "--client", "bob"});
  EXPECT_EQ(bob.rc, 1) << bob.out;
  EXPECT_NE(bob.out.find("cancel from 'bob' refused"), std::string::npos) << bob.out;
  EXPECT_NE(bob.out.find("'alice'"), std::string::npos) << bob.out;
  c.wait_log("coordinator", "cancel from 'bob' refused");
  EXPECT_FALSE(terminal(c.wait_job(a, running, 10s).state));

  // The owner cancels its job; an admin cancels anyone's.
  const CliResult alice = c.cli({"cancel", a, "--client", "alice"});
  EXPECT_EQ(alice.rc, 0) << alice.out;
  const JobStatusMsg sa = c.wait_done(a);
  EXPECT_EQ(sa.state, JobState::kCancelled);
  EXPECT_EQ(sa.message, "cancelled by 'alice'");
  const CliResult root = c.cli({"cancel", b, "--client", "root@ops"});
  EXPECT_EQ(root.rc, 0) << root.out;
  const JobStatusMsg sb = c.wait_done(b);
  EXPECT_EQ(sb.state, JobState::kCancelled);
  EXPECT_EQ(sb.message, "cancelled by 'root@ops' (admin)");

  // The owner is in the journal, so it survives a restart of the coordinator.
  const std::string journal = io::read_file(c.dir() + "/state/jobs/" + a + "/journal.log");
  EXPECT_NE(journal.find("\nowner alice\n"), std::string::npos) << journal;
}

TEST(Cluster, AnOutputOutsideTheOutRootIsRejectedAtSubmission) {
  Cluster c;
  const std::string root = c.dir() + "/outputs";
  c.start_coordinator({"--out-root", root});
  const CliResult r = c.cli({"submit", std::string(LAOF_TEST_JOBS) + "/tiny.textproto",
                             "out_dir=" + c.dir() + "/elsewhere", "--json"});
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_EQ(json_field(r.out, "state"), "rejected") << r.out;
  EXPECT_NE(r.out.find("training.out_dir"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(root), std::string::npos) << r.out;
  // Under the root it is accepted (Cluster::submit fails the test on a rejection).
  EXPECT_FALSE(c.submit("tiny.textproto", {"out_dir=" + root + "/tiny"}).empty());
}

}  // namespace
}  // namespace laof::service::testing
