// Multi-process tests: coordinator + workers + the `laof` client on loopback.
#include "cluster.h"

#include <signal.h>

#include <thread>

#include "coordinator/journal.h"
#include "io/files.h"
#include "laof_service.h"
#include "transport/topics.h"
#include "transport/wire.h"

namespace laof::service::testing {
namespace {

using namespace std::chrono_literals;

bool running_at_least(const JobStatusMsg& s, int64_t step) {
  return (s.state == JobState::kRunning && s.step >= step) || s.state == JobState::kDone ||
         s.state == JobState::kFailed;
}

TEST(Cluster, SubmitTrainResultsWithTwoWorkers) {
  Cluster c;
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2");
  const std::string job = c.submit("tiny.textproto", {});
  const JobStatusMsg st = c.wait_done(job);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(st.step, 20);
  const CliResult r = c.cli({"results", job, "--json"});
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(json_field(r.out, "params_sha256"), reference_sha("tiny.textproto", {}));
  EXPECT_NE(r.out.find("\"workers\":[\"w1\",\"w2\"]"), std::string::npos) << r.out;
  const CliResult w = c.cli({"workers"});
  EXPECT_EQ(w.rc, 0);
  EXPECT_NE(w.out.find("w1"), std::string::npos) << w.out;
  EXPECT_NE(w.out.find("w2"), std::string::npos) << w.out;
  const CliResult s = c.cli({"status", job, "--json"});
  EXPECT_EQ(json_field(s.out, "state"), "done") << s.out;
  // Issue 14 "monitoring a pool": the job's current samples per second (over the last 30 s;
  // the job took seconds) and each worker's throughput. 20 steps x 4 shards, each shard's
  // result at least its gradient (param_floats floats), so the pool sent at least that.
  EXPECT_GT(std::stod("0" + json_field(s.out, "samples_per_s")), 0.0) << s.out;
  const double param_floats = std::stod("0" + json_field(r.out, "param_floats"));
  ASSERT_GT(param_floats, 0.0) << r.out;
  const CliResult wj = c.cli({"workers", "--json"});
  double bytes_out = 0.0;
  for (const char* id : {"w1", "w2"}) {
    const size_t at = wj.out.find(std::string("{\"worker\":\"") + id + "\"");
    ASSERT_NE(at, std::string::npos) << wj.out;
    const std::string one = wj.out.substr(at, wj.out.find('}', at) - at + 1);
    auto num = [&](const char* key) { return std::stod("0" + json_field(one, key)); };
    EXPECT_GT(num("shards_per_s"), 0.0) << one;
    EXPECT_LT(num("shards_per_s"), 80.0 / 0.1) << one;  // not 80 shards in under 0.1 s
    EXPECT_GT(num("mean_shard_ms"), 0.0) << one;
    EXPECT_LT(num("mean_shard_ms"), 10000.0) << one;
    EXPECT_GE(num("bytes_in"), param_floats * 4) << one;  // at least one step's parameters
    EXPECT_GT(num("bytes_in_per_s"), 0.0) << one;
    EXPECT_GT(num("bytes_out_per_s"), 0.0) << one;
    bytes_out += num("bytes_out");
  }
  EXPECT_GE(bytes_out, 20 * 4 * param_floats * 4) << wj.out;
  const CliResult wt = c.cli({"workers"});
  EXPECT_NE(wt.out.find("SHARD/S"), std::string::npos) << wt.out;
  const CliResult l = c.cli({"logs", job});
  EXPECT_NE(l.out.find("running"), std::string::npos) << l.out;
  EXPECT_NE(l.out.find("done"), std::string::npos) << l.out;
}

// Jobs on 1, 2, ... max_workers workers (the third with one thread) end with laof train's
// parameters, and every worker took part.
void expect_the_reference_bits_on_1_to(int max_workers, const std::vector<std::string>& ov) {
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  c.start_coordinator();
  for (int n = 1; n <= max_workers; ++n) {
    c.start_worker("w" + std::to_string(n), n == 3 ? 1 : 2);  // w1 alone, w1+w2, w1+w2+w3
    std::this_thread::sleep_for(300ms);
    const std::string job = c.submit("tiny.textproto", ov);
    const JobStatusMsg st = c.wait_done(job);
    ASSERT_EQ(st.state, JobState::kDone) << st.message;
    const CliResult r = c.cli({"results", job, "--json"});
    EXPECT_EQ(json_field(r.out, "params_sha256"), expect) << n << " workers: " << r.out;
    for (int k = 1; k <= n; ++k)
      EXPECT_NE(r.out.find("\"w" + std::to_string(k) + "\""), std::string::npos)
          << n << " workers: " << r.out;
  }
}

TEST(Cluster, FinalParametersAreBitwiseIndependentOfTheWorkerCount) {
  expect_the_reference_bits_on_1_to(3, {"steps=12", "micro_shards=6", "batch_size=12"});
}

// The transformer backbone (issue 18) over the pool: 1 and 2 workers give laof train's bits.
TEST(Cluster, TransformerBackboneIsBitwiseIndependentOfTheWorkerCount) {
  const std::vector<std::string> ov = {"steps=6",
                                       "model.backbone=st_transformer",
                                       "model.transformer.patch=4",
                                       "model.transformer.dim=16",
                                       "model.transformer.heads=2",
                                       "model.transformer.depth=1"};
  EXPECT_NE(reference_sha("tiny.textproto", ov), reference_sha("tiny.textproto", {"steps=6"}))
      << "the backbone was ignored";
  expect_the_reference_bits_on_1_to(2, ov);
}

TEST(Cluster, WorkerKilledMidJob) {
  const std::vector<std::string> ov = {"steps=150"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2");
  // Both in the pool before the job (with faster steps the job once ended on w1 alone before
  // w2 joined, and w2 was never lost); the loss is awaited, since the job may end on w1
  // before w2's lease runs out.
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", ov);
  c.wait_job(
      job, [](const JobStatusMsg& s) { return running_at_least(s, 10); }, 60s);
  c.worker("w2").signal(SIGKILL);
  const JobStatusMsg st = c.wait_done(job);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_LT(st.step, 1000);
  EXPECT_EQ(c.result_sha(job), expect);
  c.wait_log("coordinator", "worker w2 lost");
}

// Local SGD (sync_every 4): rounds of replicas averaged in shard order give the same final
// parameters as `laof train` with 2 workers, with one of them killed mid-job, and with 1;
// they differ from exact data parallelism.
TEST(Cluster, LocalSgdIsIndependentOfTheWorkersAndOfAKilledOne) {
  const std::vector<std::string> ov = {"steps=60", "sync_every=4", "checkpoint_every=8"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  EXPECT_NE(expect, reference_sha("tiny.textproto", {"steps=60", "checkpoint_every=8"}));
  Cluster c;
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2");
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", ov);
  c.wait_job(
      job, [](const JobStatusMsg& s) { return running_at_least(s, 16); }, 60s);
  c.worker("w2").signal(SIGKILL);
  const JobStatusMsg st = c.wait_done(job);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_EQ(c.result_sha(job), expect);
  const std::string one = c.submit("tiny.textproto", ov);
  ASSERT_EQ(c.wait_done(one).state, JobState::kDone);
  EXPECT_EQ(c.result_sha(one), expect);
}

TEST(Cluster, CoordinatorKilledAndRestartedResumesFromCheckpoint) {
  const std::vector<std::string> ov = {"steps=150", "checkpoint_every=10"};
  const std::string expect = reference_sha("tiny.textproto", ov);
  Cluster c;
  c.start_coordinator();
  c.start_worker("w1");
  c.start_worker("w2");
  const std::string job = c.submit("tiny.textproto", ov);
  c.wait_job(
      job, [](const JobStatusMsg& s) { return running_at_least(s, 25); }, 60s);
  c.coordinator().signal(SIGKILL);
  ASSERT_GE(c.coordinator().wait(5s), 0);
  c.start_coordinator();
  const JobStatusMsg st = c.wait_done(job);
  ASSERT_EQ(st.state, JobState::kDone) << st.message;
  const CliResult r = c.cli({"results", job, "--json"});
  EXPECT_EQ(json_field(r.out, "params_sha256"), expect) << r.out;
  const std::string resumed = json_field(r.out, "resumed_from");
  EXPECT_FALSE(resumed.empty() || resumed == "0") << r.out;
  EXPECT_NE(c.log("coordinator").find("resumed from the checkpoint"), std::string::npos);
  // Durability is per step, not per shard (issue 14): the journal has the step records (and
  // the checkpoints the restart resumed from) but no task record, each of which was an
  // fdatasync per micro-shard.
  const std::string path = c.dir() + "/state/jobs/" + job + "/journal.log";
  const JournalState js = replay_journal_file(path);
  EXPECT_TRUE(js.tasks_done.empty()) << path;
  EXPECT_GE(js.checkpoint_step, 10) << path;
  const std::string text = io::read_file(path);
  EXPECT_EQ(text.find("\ntask "), std::string::npos) << text.substr(0, 2000);
  EXPECT_NE(text.find("\nstep 150 "), std::string::npos) << text.substr(0, 2000);
}

TEST(Cluster, InvalidJobIsRejectedWithTheReason) {
  Cluster c;
  c.start_coordinator();
  const CliResult r =
      c.cli({"submit", std::string(LAOF_TEST_JOBS) + "/tiny.textproto", "model.method=nosuch"});
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("rejected"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("unknown method 'nosuch'"), std::string::npos) << r.out;
  const CliResult bad =
      c.cli({"submit", std::string(LAOF_TEST_JOBS) + "/tiny.textproto", "batch_size=10"});
  EXPECT_EQ(bad.rc, 1);
  EXPECT_NE(bad.out.find("multiple of micro_shards"), std::string::npos) << bad.out;
  // The client reports a local syntax error without a coordinator round trip.
  const CliResult syntax =
      c.cli({"submit", std::string(LAOF_TEST_JOBS) + "/tiny.textproto", "nosuchfield=1"});
  EXPECT_NE(syntax.rc, 0);
  EXPECT_TRUE(c.coordinator().running());
}

TEST(Cluster, MalformedSamplesDoNotCrashTheCoordinator) {
  Cluster c;
  c.start_coordinator();
  c.start_worker("w1");
  const std::vector<std::string> ov = {"steps=60"};
  const std::string job = c.submit("tiny.textproto", ov);
  c.wait_job(
      job, [](const JobStatusMsg& s) { return running_at_least(s, 2); }, 60s);
  {
    ServiceArgs a;
    const auto args = c.dds_args();
    a.dds.config_file = args[1];
    a.dds.domain = std::stoi(args[3]);
    a.ns = args[5];
    Participant p(a.dds);
    Topics t(p);
    Entity pub = make_publisher(p, a.ns), coord_pub = make_publisher(p, coord_partition(a.ns));
    Entity submit = make_writer(pub.get(), t.submit, Profile::kCommand);
    Entity workers = make_writer(pub.get(), t.worker_status, Profile::kState);
    Entity results = make_writer(coord_pub.get(), t.shard_result, Profile::kBulk);
    ASSERT_GT(wait_matched(results, 1, 5s), 0);
    ASSERT_GT(wait_matched(submit, 1, 5s), 0);
    write_msg(submit, SubmitMsg{"bad id with spaces", "x", "training {}"});
    write_msg(submit, SubmitMsg{"garbage-1", "x", "this is { not a spec"});
    WorkerStatusMsg w;
    w.worker_id = "evil";
    w.threads = -5;
    write_msg(workers, w);
    // Chunks of the running job with impossible sizes, indices and steps.
    const std::vector<float> data(1000, 1.f);
    const std::string empty;
    for (int k = 0; k < 6; ++k) {
      laof_wire_TensorChunk s{};
      s.job_id = cstr(k == 5 ? std::string("nojob") : job);
      s.worker_id = cstr(empty);
      s.error = cstr(empty);
      s.step = k == 0 ? 1000000 : 3;
      s.attempt = 1;
      s.task = k == 1 ? -7 : 12;
      s.chunk = k == 2 ? 99 : 0;
      s.n_chunks = k == 3 ? 4000000000u : 1;
      s.total_floats = k == 4 ? (uint64_t{1} << 62) : 1000;
      s.data._buffer = const_cast<float*>(data.data());
      s.data._length = s.data._maximum = 1000;
      s.data._release = false;
      ASSERT_EQ(dds_write(results.get(), &s), 0);
    }
    std::this_thread::sleep_for(500ms);
  }
  const JobStatusMsg st = c.wait_done(job);
  EXPECT_EQ(st.state, JobState::kDone) << st.message;
  EXPECT_TRUE(c.coordinator().running());
  EXPECT_EQ(c.result_sha(job), reference_sha("tiny.textproto", ov));
  EXPECT_NE(c.log("coordinator").find("rejected submission garbage-1"), std::string::npos);
}

TEST(Cluster, CancelStopsARunningJob) {
  Cluster c;
  c.start_coordinator();
  c.start_worker("w1");
  const std::string job = c.submit("tiny.textproto", {"steps=100000"});
  c.wait_job(
      job, [](const JobStatusMsg& s) { return running_at_least(s, 1); }, 60s);
  const CliResult r = c.cli({"cancel", job});
  EXPECT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("cancelled"), std::string::npos) << r.out;
  EXPECT_EQ(c.wait_done(job).state, JobState::kCancelled);
}

TEST(Cluster, LateStepNamesTheWorkersItWaitsFor) {
  Cluster c;
  c.start_coordinator({"--step-timeout", "0.3"});
  c.start_worker("w1");
  const std::string job = c.submit("tiny.textproto", {"steps=100000"});
  c.wait_job(
      job, [](const JobStatusMsg& s) { return running_at_least(s, 1); }, 60s);
  // A stopped worker holds its shards; the step is reported late (naming it) well before
  // its DDS lease (1 s) ends.
  c.worker("w1").signal(SIGSTOP);
  const JobStatusMsg st = c.wait_job(
      job, [](const JobStatusMsg& s) { return !s.message.empty(); }, 20s);
  c.worker("w1").signal(SIGCONT);
  EXPECT_NE(st.message.find("late"), std::string::npos) << st.message;
  EXPECT_NE(st.message.find("waiting for w1"), std::string::npos) << st.message;
  EXPECT_EQ(st.waiting_for, "w1");
  EXPECT_NE(c.log("coordinator").find("waiting for w1"), std::string::npos);
  c.cli({"cancel", job});
}

TEST(Cluster, SigtermExitsCleanly) {
  Cluster c;
  c.start_coordinator();
  c.start_worker("w1");
  // Both programs install their stop handlers before they log "up" (a fixed sleep was too
  // short on a loaded machine: SIGTERM arrived before main had run).
  c.wait_log("coordinator", "coordinator up");
  c.wait_log("w1", "worker w1 up");
  c.worker("w1").signal(SIGTERM);
  c.coordinator().signal(SIGTERM);
  EXPECT_EQ(c.worker("w1").wait(5s), 0);
  EXPECT_EQ(c.coordinator().wait(5s), 0);
  EXPECT_NE(c.log("coordinator").find("stopping (signal 15)"), std::string::npos);
  EXPECT_NE(c.log("w1").find("stopping (signal 15)"), std::string::npos);
}

// Issue 14, defect 1: a library that starts a thread before main (OpenBLAS's pthread build,
// through OpenCV -> libblas) has SIGTERM unblocked there. The programs must still stop cleanly
// whichever thread the kernel picks: exit 0 with "stopping" logged, here mid-job.
TEST(Cluster, SigtermExitsCleanlyWithThreadsStartedBeforeMain) {
  const std::vector<std::string> env = {std::string("LD_PRELOAD=") + LAOF_EARLY_THREAD_LIB};
  Cluster c;
  c.start_coordinator({}, env);
  c.start_worker("w1", 2, env);
  c.start_worker("w2", 2, env);
  c.wait_workers(2);
  const std::string job = c.submit("tiny.textproto", {"steps=100000"});
  c.wait_job(
      job, [](const JobStatusMsg& s) { return running_at_least(s, 2); }, 60s);
  // The assumption itself: the library ran and started its thread in every process.
  for (const char* p : {"coordinator", "w1", "w2"})
    ASSERT_NE(c.log(p).find("early_thread: started a thread before main"), std::string::npos)
        << p << ": " << c.log(p);
  c.worker("w1").signal(SIGTERM);
  EXPECT_EQ(c.worker("w1").wait(10s), 0) << c.log("w1");
  c.coordinator().signal(SIGINT);  // Ctrl-C takes the same path
  EXPECT_EQ(c.coordinator().wait(10s), 0) << c.log("coordinator");
  c.worker("w2").signal(SIGTERM);
  EXPECT_EQ(c.worker("w2").wait(10s), 0) << c.log("w2");
  EXPECT_NE(c.log("coordinator").find("stopping (signal 2)"), std::string::npos)
      << c.log("coordinator");
  EXPECT_NE(c.log("w1").find("stopping (signal 15)"), std::string::npos) << c.log("w1");
  EXPECT_NE(c.log("w2").find("stopping (signal 15)"), std::string::npos) << c.log("w2");
}

}  // namespace
}  // namespace laof::service::testing
