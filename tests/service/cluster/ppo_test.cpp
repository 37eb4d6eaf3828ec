// PPO jobs over the service (issue 15 item 5): the coordinator's learner with rollout groups,
// update micro-shards and evaluation groups computed by the workers must give `laof train`'s
// job bit for bit -- parameters, evaluations, training-episode returns, the whole
// metrics.jsonl -- on one worker, on two, and with one of two killed mid-job.
#include <google/protobuf/text_format.h>
#include <signal.h>

#include <filesystem>

#include "cluster.h"
#include "envs/generate.h"
#include "io/files.h"
#include "jobs/job_spec.h"
#include "jobs/ppo_job.h"
#include "jobs/task_specs.h"

namespace laof::service::testing {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

proto::PpoSummary read_summary(const std::string& dir) {
  proto::PpoSummary s;
  EXPECT_TRUE(
      google::protobuf::TextFormat::ParseFromString(io::read_file(dir + "/summary.textproto"), &s))
      << dir;
  return s;
}

// A fish dataset (16 px, 12 episodes) for the environment, generated here; and the job run
// in this process into DIR/local.
struct PpoFixture {
  std::string data, local;
  proto::PpoSummary reference;
  PpoFixture(const std::string& dir, const std::vector<std::string>& ov) {
    data = dir + "/fish16";
    envs::GenerateOptions g =
        jobs::generate_options(load_job("fish16-dataset.textproto", {}).dataset());
    g.out_dir = data;
    envs::generate_dataset(g);
    local = dir + "/local";
    jobs::PpoRunOptions o;
    o.out_dir = local;
    o.threads = 2;
    reference = jobs::run_ppo_job(load_job("fish16-ppo.textproto", overrides(ov)), o);
  }
  std::vector<std::string> overrides(std::vector<std::string> ov) const {
    ov.push_back("training.data.dataset_dir=" + data);
    return ov;
  }
};

// The service's outputs in `out` against the local run's.
void expect_same_as_local(const PpoFixture& f, const std::string& out) {
  const proto::PpoSummary s = read_summary(out);
  EXPECT_EQ(s.params_sha256(), f.reference.params_sha256());
  EXPECT_EQ(s.iterations(), f.reference.iterations());
  EXPECT_EQ(s.eval_start().mean_return(), f.reference.eval_start().mean_return());
  EXPECT_EQ(s.eval_end().mean_return(), f.reference.eval_end().mean_return());
  EXPECT_EQ(s.eval_end().episodes(), 20);
  EXPECT_EQ(s.train_return_last(), f.reference.train_return_last());
  EXPECT_EQ(io::read_file(out + "/metrics.jsonl"), io::read_file(f.local + "/metrics.jsonl"));
  EXPECT_TRUE(fs::exists(out + "/ppo.safetensors"));
}

TEST(ClusterPpo, OneAndTwoWorkersGiveLaofTrainsJob) {
  Cluster c;
  const PpoFixture f(c.dir(), {});
  ASSERT_EQ(f.reference.iterations(), 2);
  ASSERT_GT(f.reference.eval_end().episodes(), 0);
  c.start_coordinator();
  c.start_worker("w1");
  c.wait_workers(1);
  const std::string one =
      c.submit("fish16-ppo.textproto", f.overrides({"training.out_dir=" + c.dir() + "/one"}));
  const JobStatusMsg s1 = c.wait_done(one);
  ASSERT_EQ(s1.state, JobState::kDone) << s1.message;
  EXPECT_EQ(s1.step, 2);
  expect_same_as_local(f, c.dir() + "/one");
  EXPECT_EQ(c.result_sha(one), f.reference.params_sha256());
  c.start_worker("w2", 1);
  c.wait_workers(2);
  const std::string two =
      c.submit("fish16-ppo.textproto", f.overrides({"training.out_dir=" + c.dir() + "/two"}));
  const JobStatusMsg s2 = c.wait_done(two);
  ASSERT_EQ(s2.state, JobState::kDone) << s2.message;
  expect_same_as_local(f, c.dir() + "/two");
  const CliResult r = c.cli({"results", two, "--json"});
  EXPECT_NE(r.out.find("\"workers\":[\"w1\",\"w2\"]"), std::string::npos) << r.out;
  EXPECT_EQ(json_field(r.out, "rollout_groups"), "2") << r.out;
  EXPECT_EQ(json_field(r.out, "env_steps"), "1536") << r.out;
  const CliResult st = c.cli({"status", two, "--json"});
  EXPECT_EQ(json_field(st.out, "kind"), "ppo") << st.out;
}

// A coordinator and workers w1, w2, and the job with `ov` submitted, writing into DIR/svc.
std::string submit_on_two_workers(Cluster& c, const PpoFixture& f,
                                  const std::vector<std::string>& ov) {
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2");
  c.wait_workers(2);
  std::vector<std::string> all = f.overrides(ov);
  all.push_back("training.out_dir=" + c.dir() + "/svc");
  return c.submit("fish16-ppo.textproto", all);
}

TEST(ClusterPpo, AWorkerKilledMidJobChangesNoBit) {
  Cluster c;
  const std::vector<std::string> longer = {"env_steps=6144", "eval_every=2"};  // 8 iterations
  const PpoFixture f(c.dir(), longer);
  ASSERT_EQ(f.reference.iterations(), 8);
  const std::string job = submit_on_two_workers(c, f, longer);
  c.wait_job(job, at_least(2), 90s);
  c.worker("w2").signal(SIGKILL);
  const JobStatusMsg st = c.wait_done(job, 150s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(st.step, 8);
  expect_same_as_local(f, c.dir() + "/svc");
  c.wait_log("coordinator", "worker w2 lost");
}

// The coordinator killed (-9) mid-job and started again resumes from the last iteration's
// checkpoint: the same bits as the uninterrupted run, and the iterations before the
// checkpoint are not run twice.
TEST(ClusterPpo, ACoordinatorKilledMidJobResumesFromItsLastIteration) {
  Cluster c;
  const std::vector<std::string> longer = {"env_steps=9216", "eval_every=4"};  // 12 iterations
  const PpoFixture f(c.dir(), longer);
  ASSERT_EQ(f.reference.iterations(), 12);
  const std::string job = submit_on_two_workers(c, f, longer);
  const JobStatusMsg before = c.wait_job(job, at_least(3), 90s);
  ASSERT_EQ(before.state, JobState::kRunning) << before.message;
  c.coordinator().signal(SIGKILL);
  EXPECT_GE(c.coordinator().wait(5s), 0);
  c.start_coordinator();
  const JobStatusMsg st = c.wait_done(job, 150s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(st.step, 12);
  expect_same_as_local(f, c.dir() + "/svc");
  const CliResult r = c.cli({"results", job, "--json"});
  const int resumed = std::stoi("0" + json_field(r.out, "resumed_from"));
  EXPECT_GE(resumed, 3) << r.out;
  EXPECT_LT(resumed, 12) << r.out;
  c.wait_log("coordinator", "resumed after " + std::to_string(resumed) + " iterations");
}

// A bad spec is refused at submission with the field named; a policy checkpoint that does
// not exist fails the job with the path, and the coordinator goes on.
TEST(ClusterPpo, BadSpecsAreRefusedOrFailWithTheReason) {
  Cluster c;
  c.start_coordinator();
  c.start_worker("w1");
  auto refusal = [&](const std::string& override) {
    const CliResult r = c.cli({"submit", jobs_file("fish16-ppo.textproto"), override});
    EXPECT_EQ(r.rc, 1) << r.out;
    EXPECT_NE(r.out.find("rejected"), std::string::npos) << r.out;
    return r.out;
  };
  EXPECT_NE(refusal("envs=-3").find("envs must be positive"), std::string::npos);
  EXPECT_NE(refusal("lr=-1").find("lr must be positive"), std::string::npos);
  const std::string missing =
      c.submit("fish16-ppo.textproto", {"training.data.dataset_dir=" + c.dir() + "/nothing-here",
                                        "training.out_dir=" + c.dir() + "/x"});
  const JobStatusMsg m = c.wait_done(missing, 30s);
  EXPECT_EQ(m.state, JobState::kFailed);
  EXPECT_NE(m.message.find("nothing-here"), std::string::npos) << m.message;
}

}  // namespace
}  // namespace laof::service::testing
