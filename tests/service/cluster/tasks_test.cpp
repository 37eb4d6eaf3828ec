// Dataset-generation, flow-extraction and dataset-backed training jobs over the service,
// checked against the single-process commands (`laof dataset generate`, `laof flow extract`,
// jobs::TrainingRun) on the same inputs.
#include <google/protobuf/text_format.h>
#include <signal.h>

#include <cstring>
#include <filesystem>
#include <functional>
#include <sstream>
#include <thread>

#include "cluster.h"
#include "coordinator/journal.h"
#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "envs/generate.h"
#include "flow/job.h"
#include "flow/part.h"
#include "io/files.h"
#include "jobs/job_spec.h"
#include "jobs/run.h"
#include "jobs/task_specs.h"

namespace laof::service::testing {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

template <typename T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

// Every file, attribute and field of two datasets, bit for bit (floats by their bits).
void expect_same_dataset(const std::string& a, const std::string& b) {
  const auto fa = flow::dataset_files(a), fb = flow::dataset_files(b);
  ASSERT_EQ(fa.size(), fb.size());
  ASSERT_FALSE(fa.empty());
  for (size_t i = 0; i < fa.size(); ++i) {
    EXPECT_EQ(fs::path(fa[i]).filename(), fs::path(fb[i]).filename());
    const data::TrajectoryFileReader ra(fa[i]), rb(fb[i]);
    EXPECT_EQ(ra.attributes(), rb.attributes()) << fa[i];
    ASSERT_EQ(ra.groups(), rb.groups()) << fa[i];
    for (const std::string& g : ra.groups()) {
      const data::Trajectory x = ra.read(g), y = rb.read(g);
      const std::string where = fa[i] + ":" + g;
      EXPECT_EQ(x.T, y.T) << where;
      EXPECT_EQ(x.H, y.H) << where;
      EXPECT_EQ(x.W, y.W) << where;
      EXPECT_TRUE(same_bits(x.obs, y.obs)) << where;
      EXPECT_TRUE(same_bits(x.ta, y.ta)) << where;
      EXPECT_TRUE(same_bits(x.actions, y.actions)) << where;
      EXPECT_TRUE(same_bits(x.done, y.done)) << where;
      EXPECT_TRUE(same_bits(x.rewards, y.rewards)) << where;
      EXPECT_TRUE(same_bits(x.ep_returns, y.ep_returns)) << where;
      EXPECT_TRUE(same_bits(x.gt_mask, y.gt_mask)) << where;
      EXPECT_TRUE(same_bits(x.gt_flow, y.gt_flow)) << where;
      EXPECT_TRUE(same_bits(x.obs_of, y.obs_of)) << where;
      EXPECT_TRUE(same_bits(x.obs_sam, y.obs_sam)) << where;
      EXPECT_TRUE(same_bits(x.mask_nums, y.mask_nums)) << where;
      EXPECT_TRUE(same_bits(x.obs_render, y.obs_render)) << where;
      EXPECT_EQ(x.attributes, y.attributes) << where;
    }
  }
  const fs::path ma = fs::path(a) / data::kManifestName, mb = fs::path(b) / data::kManifestName;
  ASSERT_EQ(fs::exists(ma), fs::exists(mb));
  if (fs::exists(ma)) {
    EXPECT_EQ(data::manifest_to_json(data::read_manifest(ma.string())).dump(),
              data::manifest_to_json(data::read_manifest(mb.string())).dump());
  }
}

// What `laof dataset generate` writes for the spec (one process).
void generate_locally(const proto::JobSpec& spec, const std::string& out) {
  envs::GenerateOptions o = jobs::generate_options(spec.dataset());
  o.out_dir = out;
  envs::generate_dataset(o);
}

// What `laof flow extract DIR` (the task's defaults) writes.
void extract_locally(const std::string& dir, const proto::JobSpec& flow_spec) {
  flow::JobOptions o;
  o.settings = jobs::flow_settings(flow_spec.flow());
  o.threads = 2;
  flow::run_flow_job(dir, o);
}

// Kills worker w2 (-9) once `job` has done `worker_at` steps, then the coordinator (-9) at
// `coordinator_at`, restarts the coordinator and waits for the job to end. Returns the
// status seen just before the coordinator was killed; the job must end done.
JobStatusMsg kill_w2_and_coordinator(Cluster& c, const std::string& job, int64_t worker_at,
                                     int64_t coordinator_at) {
  c.wait_job(job, at_least(worker_at), 60s);
  c.worker("w2").signal(SIGKILL);
  const JobStatusMsg before = c.wait_job(job, at_least(coordinator_at), 60s);
  c.coordinator().signal(SIGKILL);
  EXPECT_GE(c.coordinator().wait(5s), 0);
  c.start_coordinator();
  const JobStatusMsg st = c.wait_done(job, 120s);
  EXPECT_EQ(st.state, JobState::kDone) << st.message;
  std::printf("coordinator killed at %s %lld/%lld\n", to_string(before.state).c_str(),
              static_cast<long long>(before.step), static_cast<long long>(before.total));
  return before;
}

void copy_dir(const std::string& from, const std::string& to) {
  fs::remove_all(to);
  fs::copy(from, to, fs::copy_options::recursive);
}

TEST(ClusterTasks, DatasetJobEqualsLocalGenerate) {
  Cluster c;
  const std::string out = c.dir() + "/svc", ref = c.dir() + "/ref";
  const proto::JobSpec spec = load_job("fish16-dataset.textproto", {"out_dir=" + out});
  generate_locally(spec, ref);
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2");
  c.wait_workers(2);
  const std::string job = c.submit("fish16-dataset.textproto", {"out_dir=" + out});
  const JobStatusMsg st = c.wait_done(job, 60s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(st.total, 4 + 1);  // 12 episodes in tasks of 3, then the merge
  expect_same_dataset(ref, out);
  EXPECT_FALSE(fs::exists(out + "/.dataset-parts"));
  const CliResult r = c.cli({"results", job, "--json"});
  EXPECT_NE(r.out.find("\"workers\":[\"w1\",\"w2\"]"), std::string::npos) << r.out;
  // A second job into the same directory is refused (no overwrite), with the reason.
  const std::string again = c.submit("fish16-dataset.textproto", {"out_dir=" + out});
  const JobStatusMsg st2 = c.wait_done(again, 30s);
  EXPECT_EQ(st2.state, JobState::kFailed);
  EXPECT_NE(st2.message.find("already holds a dataset"), std::string::npos) << st2.message;
}

TEST(ClusterTasks, FlowJobEqualsLocalExtractAndReusesParts) {
  Cluster c;
  const std::string base = c.dir() + "/base", svc = c.dir() + "/svc", ref = c.dir() + "/ref";
  generate_locally(load_job("fish16-dataset.textproto", {}), base);
  copy_dir(base, svc);
  copy_dir(base, ref);
  const proto::JobSpec fspec = load_job("fish16-flow.textproto", {"dataset_dir=" + ref});
  extract_locally(ref, fspec);
  // One part computed beforehand (as by an earlier, killed run): the job must not redo it.
  const std::string first = flow::dataset_files(svc)[0];
  const flow::FlowSettings s = jobs::flow_settings(fspec.flow());
  flow::write_part_file(flow::part_file_path(first, 0, 2),
                        flow::process_trajectories(first, 0, 2, s));
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2");
  c.wait_workers(2);
  // `laof submit --wait` follows the job to its end and prints the result.
  const CliResult r =
      c.cli({"submit", jobs_file("fish16-flow.textproto"), "dataset_dir=" + svc, "--wait"}, 90s);
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("result: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"skipped\":1"), std::string::npos) << r.out;
  expect_same_dataset(ref, svc);
  EXPECT_FALSE(fs::exists(svc + "/.flow-parts"));
  // Finished files are not touched again: a rerun has no tasks.
  const std::string job2 = c.submit("fish16-flow.textproto", {"dataset_dir=" + svc});
  const JobStatusMsg st2 = c.wait_done(job2, 30s);
  EXPECT_EQ(st2.state, JobState::kDone) << st2.message;
  EXPECT_EQ(st2.total, 0);
}

TEST(ClusterTasks, FlowJobSurvivesWorkerAndCoordinatorKills) {
  Cluster c;
  const std::string svc = c.dir() + "/svc", ref = c.dir() + "/ref";
  generate_locally(load_job("fish16-dataset.textproto", {}), ref);
  copy_dir(ref, svc);
  const std::vector<std::string> ov = {"chunk=1", "estimator=tvl1"};  // slower: room to kill
  std::vector<std::string> ref_ov = ov;
  ref_ov.push_back("dataset_dir=" + ref);
  extract_locally(ref, load_job("fish16-flow.textproto", ref_ov));
  c.start_coordinator();
  c.start_worker("w1", 1);
  c.start_worker("w2", 1);
  c.wait_workers(2);
  std::vector<std::string> svc_ov = ov;
  svc_ov.push_back("dataset_dir=" + svc);
  const std::string job = c.submit("fish16-flow.textproto", svc_ov);
  const JobStatusMsg before = kill_w2_and_coordinator(c, job, 1, 3);
  if (HasFailure()) return;
  expect_same_dataset(ref, svc);
  if (before.state == JobState::kRunning) {
    const CliResult r = c.cli({"results", job, "--json"});
    const std::string skipped = json_field(r.out, "skipped");
    ASSERT_FALSE(skipped.empty()) << r.out;
    EXPECT_GE(std::stoll(skipped), before.step) << r.out;  // done before the kill: not redone
  }
}

// dataset -> flow -> training submitted at once: each waits for the one writing its directory;
// the trained parameters equal one in-process TrainingRun, with 2 workers and with 1.
TEST(ClusterTasks, PipelineTrainsLaofActionOnAGeneratedDatasetWithFlow) {
  Cluster c;
  const std::string data = c.dir() + "/fish16";
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2");
  c.wait_workers(2);
  const std::string gen = c.submit("fish16-dataset.textproto", {"out_dir=" + data});
  const std::string flow = c.submit("fish16-flow.textproto", {"dataset_dir=" + data});
  const std::vector<std::string> tov = {"data.dataset_dir=" + data};
  const std::string train = c.submit("fish16-train.textproto", tov);
  const JobStatusMsg st = c.wait_done(train, 120s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(c.wait_done(gen, 5s).state, JobState::kDone);
  EXPECT_EQ(c.wait_done(flow, 5s).state, JobState::kDone);
  const std::string expect = reference_sha("fish16-train.textproto", tov);
  EXPECT_EQ(c.result_sha(train), expect);
  // The order held: flow started after the dataset was done, training after the flow.
  const std::string log = c.log("coordinator");
  const auto pos = [&](const std::string& job, const std::string& what) {
    return log.find("job " + job + ": " + what);
  };
  EXPECT_LT(pos(gen, "done"), pos(flow, "running")) << log;
  EXPECT_LT(pos(flow, "done"), pos(train, "running")) << log;
  // Stages 2-3 as an evaluation job from the final checkpoint, with stage 2 spread over both
  // workers: the same summary (the distilled policy included) as `laof train
  // --from-checkpoint` in this process.
  const std::string ckpt = json_field(c.cli({"results", train, "--json"}).out, "checkpoint");
  ASSERT_FALSE(ckpt.empty());
  const auto eval_overrides = [&](const std::string& out) {
    // 20 episodes and both decoders: stage 3's rollouts are 2 x 2 evaluate_rollout tasks.
    return std::vector<std::string>{"checkpoint=" + ckpt, "out_dir=" + c.dir() + "/" + out,
                                    "training.data.dataset_dir=" + data,
                                    "training.decoder.episodes=20", "training.decoder.input=both"};
  };
  const std::string ev = c.submit("fish16-eval.textproto", eval_overrides("eval"));
  const JobStatusMsg es = c.wait_done(ev, 120s);
  ASSERT_EQ(es.state, JobState::kDone) << es.message;
  const CliResult er = c.cli({"results", ev, "--json"});
  EXPECT_NE(er.out.find("\"workers\":[\"w1\",\"w2\"]"), std::string::npos) << er.out;
  const auto summary = [&](const std::string& out) {
    proto::RunSummary s;
    EXPECT_TRUE(google::protobuf::TextFormat::ParseFromString(
        io::read_file(c.dir() + "/" + out + "/summary.textproto"), &s));
    return s;
  };
  const proto::RunSummary remote = summary("eval");
  proto::JobSpec espec =
      jobs::parse_spec(io::read_file(std::string(LAOF_TEST_JOBS) + "/fish16-eval.textproto"));
  jobs::apply_overrides(espec, eval_overrides("eval-local"));
  jobs::RunOptions o;
  o.out_dir = c.dir() + "/eval-local";
  o.stage1_checkpoint = ckpt;
  const proto::RunSummary local = jobs::run_training_job(jobs::evaluation_training_spec(espec), o);
  EXPECT_EQ(remote.params_sha256(), local.params_sha256());
  EXPECT_EQ(remote.params_sha256(), expect);
  ASSERT_FALSE(local.policy_sha256().empty());
  EXPECT_EQ(remote.policy_sha256(), local.policy_sha256());
  EXPECT_EQ(json_field(er.out, "params_sha256"), local.policy_sha256()) << er.out;
  EXPECT_EQ(remote.distill_steps(), local.distill_steps());
  EXPECT_EQ(remote.distill_loss(), local.distill_loss());
  EXPECT_EQ(remote.distill_test_mse(), local.distill_test_mse());
  EXPECT_EQ(remote.probe(0).held_out(), local.probe(0).held_out());
  EXPECT_EQ(remote.decoder_train_score(), local.decoder_train_score());
  EXPECT_EQ(remote.rollout().SerializeAsString(), local.rollout().SerializeAsString());
  EXPECT_EQ(remote.rollout_policy_decoder().SerializeAsString(),
            local.rollout_policy_decoder().SerializeAsString());
  EXPECT_EQ(remote.rollout().episodes(), 20);
  EXPECT_EQ(remote.rollout_policy_decoder().episodes(), 20);
  // The rollouts ran as tasks of their own (two groups of each decoder), not in the evaluate
  // task.
  const std::string journal = io::read_file(c.dir() + "/state/jobs/" + ev + "/journal.log");
  int rollout_tasks = 0;
  for (size_t at = journal.find("task evaluate_rollout "); at != std::string::npos;
       at = journal.find("task evaluate_rollout ", at + 1))
    ++rollout_tasks;
  EXPECT_EQ(rollout_tasks, 4) << journal;
  // The workers distilled the policy, not the evaluation task.
  EXPECT_EQ(io::read_file(c.dir() + "/eval/metrics.jsonl").find("distill/loss"), std::string::npos);
  // Issue 15: the coordinator logs stage 2's test-MSE ratio curve as `laof train` does, point
  // for point (the distributed stage 2 is bitwise the local one).
  const auto curve = [](const std::string& path) {
    std::string lines;
    std::istringstream in(io::read_file(path));
    for (std::string l; std::getline(in, l);)
      if (l.find("distill/test_mse_ratio") != std::string::npos) lines += l + "\n";
    return lines;
  };
  const std::string remote_curve = curve(c.dir() + "/state/jobs/" + ev + "/metrics.jsonl");
  EXPECT_FALSE(remote_curve.empty());
  EXPECT_EQ(remote_curve, curve(c.dir() + "/eval-local/metrics.jsonl"));
  EXPECT_GT(local.distill_test_variance(), 0.0);
  EXPECT_EQ(remote.distill_test_mse_ratio(), local.distill_test_mse_ratio());
  // A training job with all three stages: stage 1, then the same stages 2-3 in <job>/eval.
  std::vector<std::string> all = tov;
  // Without a shared out_dir it is refused, with the reason.
  for (const char* kv : {"distill.steps=6"}) all.push_back(kv);
  const CliResult refused =
      c.cli({"submit", jobs_file("fish16-train.textproto"), all[0], all[1], "--json"});
  EXPECT_EQ(refused.rc, 1) << refused.out;
  EXPECT_NE(refused.out.find("training.out_dir is required"), std::string::npos) << refused.out;
  all.push_back("out_dir=" + c.dir() + "/full");
  for (const char* kv :
       {"probe.steps=100", "probe.samples=128", "decoder.steps=10", "decoder.episodes=20",
        "decoder.input=both", "decoder.max_episode_steps=10"})
    all.push_back(kv);
  const std::string full = c.submit("fish16-train.textproto", all);
  const JobStatusMsg fs3 = c.wait_done(full, 120s);
  ASSERT_EQ(fs3.state, JobState::kDone) << fs3.message;
  EXPECT_EQ(fs3.total, 8 + 6 + 1);
  EXPECT_EQ(c.result_sha(full), expect);
  const CliResult fr = c.cli({"results", full, "--json"});
  EXPECT_NE(fr.out.find("\"policy_sha256\":\"" + local.policy_sha256() + "\""), std::string::npos)
      << fr.out;
  EXPECT_EQ(json_field(fr.out, "checkpoint"), c.dir() + "/full/final.safetensors") << fr.out;
  const std::string job_dir = fs::path(json_field(fr.out, "checkpoint")).parent_path().string();
  proto::RunSummary full_sum;
  ASSERT_TRUE(google::protobuf::TextFormat::ParseFromString(
      io::read_file(job_dir + "/eval/summary.textproto"), &full_sum));
  EXPECT_EQ(full_sum.policy_sha256(), local.policy_sha256());
  EXPECT_EQ(full_sum.distill_loss(), local.distill_loss());
  EXPECT_EQ(full_sum.rollout().SerializeAsString(), local.rollout().SerializeAsString());
  // Issue 14, defect 6: what the workers read and write is not in the coordinator's --state.
  EXPECT_FALSE(fs::exists(c.dir() + "/state/jobs/" + full + "/eval"));
  EXPECT_EQ(job_dir.rfind(c.dir() + "/state", 0), std::string::npos) << job_dir;
  // One worker: the same parameters and the same policy.
  c.worker("w2").signal(SIGTERM);
  EXPECT_EQ(c.worker("w2").wait(5s), 0);
  std::this_thread::sleep_for(300ms);
  const std::string one = c.submit("fish16-train.textproto", tov);
  ASSERT_EQ(c.wait_done(one, 60s).state, JobState::kDone);
  EXPECT_EQ(c.result_sha(one), expect);
  const CliResult r = c.cli({"results", one, "--json"});
  EXPECT_NE(r.out.find("\"workers\":[\"w1\"]"), std::string::npos) << r.out;
  const std::string ev1 = c.submit("fish16-eval.textproto", eval_overrides("eval-1"));
  ASSERT_EQ(c.wait_done(ev1, 120s).state, JobState::kDone);
  EXPECT_EQ(summary("eval-1").policy_sha256(), local.policy_sha256());
  EXPECT_EQ(summary("eval-1").distill_loss(), local.distill_loss());
}

// Stage 2 of an evaluation job survives a worker killed mid-way and the coordinator killed
// and restarted: it resumes from its last policy checkpoint, and the summary equals the
// in-process run's.
TEST(ClusterTasks, EvaluationJobSurvivesWorkerAndCoordinatorKills) {
  Cluster c;
  const std::string data = c.dir() + "/fish16";
  generate_locally(load_job("fish16-dataset.textproto", {}), data);
  extract_locally(data, load_job("fish16-flow.textproto", {"dataset_dir=" + data}));
  jobs::RunOptions s1;
  s1.out_dir = c.dir() + "/stage1";
  jobs::run_training_job(load_job("fish16-train.textproto", {"data.dataset_dir=" + data}), s1);
  const std::string ckpt = s1.out_dir + "/ckpt-8.safetensors";
  ASSERT_TRUE(fs::exists(ckpt));
  const auto eval_overrides = [&](const std::string& out) {
    return std::vector<std::string>{"checkpoint=" + ckpt, "out_dir=" + c.dir() + "/" + out,
                                    "training.data.dataset_dir=" + data,
                                    "training.distill.steps=240", "training.checkpoint_every=20"};
  };
  c.start_coordinator();
  c.start_worker("w1", 1);
  c.start_worker("w2", 1);
  c.wait_workers(2);
  const std::string ev = c.submit("fish16-eval.textproto", eval_overrides("eval"));
  const JobStatusMsg before = kill_w2_and_coordinator(c, ev, 30, 90);
  if (HasFailure()) return;
  if (before.state == JobState::kRunning) {
    EXPECT_NE(c.log("coordinator").find("resumed from the checkpoint"), std::string::npos);
  }
  proto::RunSummary remote;
  ASSERT_TRUE(google::protobuf::TextFormat::ParseFromString(
      io::read_file(c.dir() + "/eval/summary.textproto"), &remote));
  jobs::RunOptions o;
  o.out_dir = c.dir() + "/eval-local";
  o.stage1_checkpoint = ckpt;
  const proto::RunSummary local =
      jobs::run_training_job(jobs::evaluation_training_spec(
                                 load_job("fish16-eval.textproto", eval_overrides("eval-local"))),
                             o);
  EXPECT_EQ(local.distill_steps(), 240);
  EXPECT_EQ(remote.policy_sha256(), local.policy_sha256());
  EXPECT_EQ(remote.distill_loss(), local.distill_loss());
  EXPECT_EQ(remote.distill_test_mse(), local.distill_test_mse());
  EXPECT_EQ(remote.rollout().mean_return(), local.rollout().mean_return());
}

// Behaviour cloning (model.method bc, the stage-3 upper bound) as a training job through the
// service: no stage 1, its stage 2 on true actions sharded over both workers, stage 3 on one,
// into training.out_dir. The policy, held-out accuracy and rollouts are `laof train`'s bits.
TEST(ClusterTasks, BehaviourCloningRunsThroughTheServiceWithLaofTrainsBits) {
  Cluster c;
  const std::string data = c.dir() + "/fish16";
  generate_locally(load_job("fish16-dataset.textproto", {}), data);
  const auto overrides = [&](const std::string& out) {
    return std::vector<std::string>{"data.dataset_dir=" + data,
                                    "model.method=bc",
                                    "distill.steps=30",
                                    "distill.lr=0.001",
                                    "decoder.episodes=2",
                                    "decoder.max_episode_steps=10",
                                    "out_dir=" + c.dir() + "/" + out};
  };
  c.start_coordinator();
  c.start_worker("w1", 1);
  c.start_worker("w2", 1);
  c.wait_workers(2);
  const std::string job = c.submit("fish16-train.textproto", overrides("bc"));
  const JobStatusMsg st = c.wait_done(job, 120s);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  const CliResult r = c.cli({"results", job, "--json"});
  EXPECT_NE(r.out.find("\"workers\":[\"w1\",\"w2\"]"), std::string::npos) << r.out;
  proto::RunSummary remote;
  ASSERT_TRUE(google::protobuf::TextFormat::ParseFromString(
      io::read_file(c.dir() + "/bc/summary.textproto"), &remote));
  jobs::RunOptions o;
  o.out_dir = c.dir() + "/bc-local";
  const proto::RunSummary local =
      jobs::run_training_job(load_job("fish16-train.textproto", overrides("bc-local")), o);
  EXPECT_EQ(local.method(), "bc");
  EXPECT_EQ(local.distill_steps(), 30);
  ASSERT_FALSE(local.policy_sha256().empty());
  EXPECT_EQ(remote.policy_sha256(), local.policy_sha256());
  EXPECT_EQ(json_field(r.out, "params_sha256"), local.policy_sha256()) << r.out;
  EXPECT_EQ(remote.distill_loss(), local.distill_loss());
  EXPECT_EQ(remote.bc_test_score(), local.bc_test_score());
  EXPECT_EQ(remote.bc_test_windows(), local.bc_test_windows());
  EXPECT_EQ(remote.rollout().episodes(), 2);
  EXPECT_EQ(remote.rollout().mean_return(), local.rollout().mean_return());
}

// Independent jobs run interleaved on the same pool, each with the result it has alone. Both
// are submitted before any worker exists, so both are running before either can finish (no
// race with how fast a tiny job completes).
TEST(ClusterTasks, SeveralJobsAtOnce) {
  const std::vector<std::string> a = {"steps=30", "seed=1"}, b = {"steps=30", "seed=2"};
  Cluster c;
  c.start_coordinator();
  const std::string ja = c.submit("tiny.textproto", a);
  const std::string jb = c.submit("tiny.textproto", b);
  const auto running = [](const JobStatusMsg& s) { return s.state != JobState::kQueued; };
  EXPECT_EQ(c.wait_job(ja, running, 30s).state, JobState::kRunning);
  EXPECT_EQ(c.wait_job(jb, running, 30s).state, JobState::kRunning);
  c.start_worker("w1");
  c.start_worker("w2");
  const JobStatusMsg sa = c.wait_done(ja);
  ASSERT_EQ(sa.state, JobState::kDone) << sa.message;
  ASSERT_EQ(c.wait_done(jb).state, JobState::kDone);
  EXPECT_EQ(c.result_sha(ja), reference_sha("tiny.textproto", a));
  EXPECT_EQ(c.result_sha(jb), reference_sha("tiny.textproto", b));
  const std::string log = c.log("coordinator");
  EXPECT_LT(log.find("job " + jb + ": running"), log.find("job " + ja + ": done")) << log;
}

}  // namespace
}  // namespace laof::service::testing
