// The flow job over a dataset directory: outputs equal the pipeline's, a rerun changes nothing,
// results do not depend on threads / chunking / resumed parts, corrupt files are named.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <tuple>

#include "common/temp_dir.h"
#include "data/trajectory_file.h"
#include "flow/flow_file.h"
#include "flow/job.h"
#include "flow/synthetic.h"

namespace laof::flow {
namespace {
namespace fs = std::filesystem;

using laof::test::TempDir;  // tests/common/temp_dir.h

data::Trajectory synthetic(uint64_t seed, int T) {
  SyntheticOptions o;
  o.seed = seed;
  o.T = T;
  o.size = 32;
  o.sprite = 6;
  data::Trajectory tr = make_synthetic_trajectory(o);
  tr.attributes["episode_seed"] = std::to_string(seed);
  return tr;
}

// Two files of 3 and 2 trajectories.
std::vector<std::vector<data::Trajectory>> make_dataset(const fs::path& dir) {
  std::vector<std::vector<data::Trajectory>> files{
      {synthetic(1, 5), synthetic(2, 4), synthetic(3, 6)}, {synthetic(4, 5), synthetic(5, 3)}};
  data::write_trajectory_file((dir / "train-00000.hdf5").string(), {{"env", "synthetic"}},
                              files[0]);
  data::write_trajectory_file((dir / "test-00000.hdf5").string(), {{"env", "synthetic"}}, files[1]);
  return files;
}

FlowSettings settings() {
  FlowSettings s;
  s.estimator = "dis-ultrafast";
  s.mask = "green";
  s.sigma = 0.02;
  s.scale = 2;
  return s;
}

JobOptions options(int threads, int chunk) {
  JobOptions o;
  o.settings = settings();
  o.threads = threads;
  o.chunk = chunk;
  return o;
}

struct Outputs {
  std::vector<std::vector<uint8_t>> of, sam;
  std::vector<std::vector<int8_t>> nums;
  bool operator==(const Outputs&) const = default;
};

Outputs read_outputs(const fs::path& file) {
  const data::TrajectoryFileReader r(file.string());
  Outputs o;
  for (const auto& g : r.groups()) {
    const data::Trajectory t = r.read(g, data::kObsOf | data::kObsSam | data::kMaskNums);
    o.of.push_back(t.obs_of);
    o.sam.push_back(t.obs_sam);
    o.nums.push_back(t.mask_nums);
  }
  return o;
}

std::string bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(FlowJob, WritesWhatThePipelineComputesAndKeepsEverythingElse) {
  TempDir d;
  const auto files = make_dataset(d.path());
  const JobReport rep = run_flow_job(d.path().string(), options(1, 2));
  ASSERT_TRUE(rep.failed.empty()) << rep.failed[0].second;
  EXPECT_EQ(rep.files, 2);
  EXPECT_EQ(rep.written, 2);
  EXPECT_EQ(rep.trajectories, 5);
  EXPECT_EQ(rep.frames, 5 + 4 + 6 + 5 + 3);
  EXPECT_FALSE(fs::exists(d.path() / ".flow-parts"));
  FlowPipeline p(settings());
  const char* names[] = {"train-00000.hdf5", "test-00000.hdf5"};
  for (size_t f = 0; f < 2; ++f) {
    const fs::path file = d.path() / names[f];
    const data::TrajectoryFileReader r(file.string());
    EXPECT_TRUE(settings().recorded_in(r.attributes()));
    EXPECT_EQ(r.attributes().at("env"), "synthetic");
    ASSERT_EQ(r.groups().size(), files[f].size());
    for (size_t i = 0; i < files[f].size(); ++i) {
      const data::Trajectory got = r.read(r.groups()[i]);
      const data::Trajectory& want = files[f][i];
      const TrajectoryFlow flow = p.run(want);
      EXPECT_EQ(got.obs_of, flow.obs_of);
      EXPECT_EQ(got.obs_sam, flow.obs_sam);
      EXPECT_EQ(got.mask_nums, flow.mask_nums);
      EXPECT_EQ(got.obs, want.obs);
      EXPECT_EQ(got.gt_flow, want.gt_flow);
      EXPECT_EQ(got.gt_mask, want.gt_mask);
      EXPECT_EQ(got.ta, want.ta);
      EXPECT_EQ(got.attributes.at("episode_seed"), want.attributes.at("episode_seed"));
    }
  }
}

TEST(FlowJob, RerunningAFinishedJobChangesNothing) {
  TempDir d;
  make_dataset(d.path());
  ASSERT_TRUE(run_flow_job(d.path().string(), options(1, 2)).failed.empty());
  const fs::path f = d.path() / "train-00000.hdf5";
  const std::string before = bytes_of(f);
  struct stat st0 {};
  ASSERT_EQ(::stat(f.c_str(), &st0), 0);
  const JobReport rep = run_flow_job(d.path().string(), options(2, 1));
  EXPECT_EQ(rep.skipped, 2);
  EXPECT_EQ(rep.written, 0);
  EXPECT_EQ(rep.trajectories, 0);
  struct stat st1 {};
  ASSERT_EQ(::stat(f.c_str(), &st1), 0);
  EXPECT_EQ(st0.st_mtim.tv_nsec, st1.st_mtim.tv_nsec);
  EXPECT_EQ(st0.st_mtim.tv_sec, st1.st_mtim.tv_sec);
  EXPECT_EQ(bytes_of(f), before);
  // other settings: recomputed and recorded
  JobOptions o = options(1, 2);
  o.settings.sigma = 0.05;
  EXPECT_EQ(run_flow_job(d.path().string(), o).written, 2);
  EXPECT_TRUE(flow_finished(f.string(), o.settings));
  EXPECT_FALSE(flow_finished(f.string(), settings()));
}

TEST(FlowJob, SameResultWhateverThreadsChunksOrWorkers) {
  TempDir a, b, c;
  make_dataset(a.path());
  make_dataset(b.path());
  make_dataset(c.path());
  ASSERT_TRUE(run_flow_job(a.path().string(), options(1, 5)).failed.empty());
  ASSERT_TRUE(run_flow_job(b.path().string(), options(2, 1)).failed.empty());
  // c: "workers" computed some chunks earlier (parts on disk), the job computes the rest.
  const fs::path cf = c.path() / "train-00000.hdf5";
  EXPECT_EQ(chunk_ranges(3, 2), (std::vector<std::pair<int, int>>{{0, 2}, {2, 3}}));
  write_part_file(part_file_path(cf.string(), 2, 3),
                  process_trajectories(cf.string(), 2, 3, settings()));
  // a stale part (other settings) must not be used
  FlowSettings other = settings();
  other.sigma = 0.5;
  write_part_file(part_file_path(cf.string(), 0, 2),
                  process_trajectories(cf.string(), 0, 2, other));
  const JobReport rep = run_flow_job(c.path().string(), options(1, 2));
  ASSERT_TRUE(rep.failed.empty());
  EXPECT_EQ(rep.parts_reused, 1);
  for (const char* n : {"train-00000.hdf5", "test-00000.hdf5"}) {
    EXPECT_EQ(read_outputs(a.path() / n), read_outputs(b.path() / n)) << n;
    EXPECT_EQ(read_outputs(a.path() / n), read_outputs(c.path() / n)) << n;
  }
}

TEST(FlowJob, PartsRoundTripAndRejectCorruption) {
  TempDir d;
  make_dataset(d.path());
  const FlowPart p =
      process_trajectories((d.path() / "test-00000.hdf5").string(), 0, 2, settings());
  EXPECT_EQ(p.groups, (std::vector<std::string>{"demo1", "demo2"}));
  std::string bytes = encode_part(p);
  const FlowPart q = decode_part(bytes, "x");
  EXPECT_EQ(q.attributes, p.attributes);
  EXPECT_EQ(q.flows[1].obs_sam, p.flows[1].obs_sam);
  bytes[bytes.size() / 2] ^= 1;
  EXPECT_THROW(decode_part(bytes, "x"), std::runtime_error);
  EXPECT_THROW(decode_part(bytes.substr(0, 20), "x"), std::runtime_error);
  EXPECT_THROW(process_trajectories((d.path() / "test-00000.hdf5").string(), 1, 3, settings()),
               std::invalid_argument);
}

TEST(FlowJob, CorruptInputFileIsReportedByName) {
  TempDir d;
  make_dataset(d.path());
  {
    std::ofstream bad(d.path() / "train-00001.hdf5", std::ios::binary);
    bad << "this is not an HDF5 file";
  }
  // a truncated copy of a real file
  const std::string good = bytes_of(d.path() / "test-00000.hdf5");
  {
    std::ofstream cut(d.path() / "test-00001.hdf5", std::ios::binary);
    cut << good.substr(0, good.size() / 2);
  }
  const JobReport rep = run_flow_job(d.path().string(), options(1, 2));
  EXPECT_EQ(rep.written, 2);  // the good files are still done
  ASSERT_EQ(rep.failed.size(), 2u);
  for (const auto& [file, msg] : rep.failed) {
    const std::string name = fs::path(file).filename().string();
    EXPECT_TRUE(name == "train-00001.hdf5" || name == "test-00001.hdf5") << name;
    EXPECT_NE(msg.find(name), std::string::npos) << msg;
  }
  EXPECT_THROW(dataset_files((d.path() / "missing").string()), std::runtime_error);
}

TEST(FlowJob, UsesStoredRendersWhenPresent) {
  TempDir d;
  SyntheticOptions o;
  o.size = 32;
  o.sprite = 6;
  o.scale = 2;
  o.T = 4;
  std::vector<cv::Mat> render;
  data::Trajectory t = make_synthetic_trajectory(o, &render);
  t.render_size = 64;
  for (const cv::Mat& r : render) t.obs_render.insert(t.obs_render.end(), r.datastart, r.dataend);
  data::write_trajectory_file((d.path() / "r.hdf5").string(), {}, {t});
  JobOptions opt = options(1, 4);
  opt.settings.scale = 0;  // auto: obs_render
  ASSERT_TRUE(run_flow_job(d.path().string(), opt).failed.empty());
  FlowSettings s = opt.settings;
  const TrajectoryFlow from_render = FlowPipeline(s).run(t);
  s.scale = 2;
  data::Trajectory no_render = t;
  no_render.obs_render.clear();
  no_render.render_size = 0;
  const TrajectoryFlow upsampled = FlowPipeline(s).run(no_render);
  const data::Trajectory got = data::read_trajectory((d.path() / "r.hdf5").string(), "demo1");
  EXPECT_EQ(got.obs_of, from_render.obs_of);
  EXPECT_NE(got.obs_of, upsampled.obs_of);  // the renders were used, not upsampled frames
  EXPECT_EQ(got.obs_render, t.obs_render);
}

// A job killed at random moments leaves every file either as it was or complete, and the
// rerun finishes with the same outputs as an uninterrupted run.
TEST(FlowJob, KilledJobLeavesWholeFilesAndResumes) {
  TempDir ref, d;
  make_dataset(ref.path());
  make_dataset(d.path());
  ASSERT_TRUE(run_flow_job(ref.path().string(), options(1, 1)).failed.empty());
  int killed_mid_way = 0;
  for (int delay_ms : {2, 10, 30, 60, 120, 250}) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const JobReport r = run_flow_job(d.path().string(), options(1, 1));
      ::_exit(r.failed.empty() ? 0 : 3);
    }
    ::usleep(static_cast<useconds_t>(delay_ms) * 1000);
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    if (WIFSIGNALED(status)) ++killed_mid_way;
    // every file is readable and either untouched or finished
    for (const char* n : {"train-00000.hdf5", "test-00000.hdf5"}) {
      const data::TrajectoryFileReader r((d.path() / n).string());
      const bool done = settings().recorded_in(r.attributes());
      for (const auto& g : r.groups())
        EXPECT_EQ(r.inspect(g).has("obs_of"), done) << n << " " << g << " after " << delay_ms;
    }
  }
  EXPECT_GT(killed_mid_way, 0);
  const JobReport rep = run_flow_job(d.path().string(), options(1, 1));
  ASSERT_TRUE(rep.failed.empty());
  for (const char* n : {"train-00000.hdf5", "test-00000.hdf5"})
    EXPECT_EQ(read_outputs(ref.path() / n), read_outputs(d.path() / n)) << n;
  EXPECT_FALSE(fs::exists(d.path() / ".flow-parts"));
}

// The HDF5 adapter shares laof_data's handle owner, and its errors carry HDF5's own message
// (they used to end at "cannot open as HDF5").
TEST(FlowFile, AnUnreadableSourceIsNamedWithHdf5sMessage) {
  TempDir d;
  const std::string f = (d.path() / "a.hdf5").string();
  data::write_trajectory_file(f, {}, {synthetic(1, 4)});
  const SourceInfo info = inspect_source(f);
  std::ofstream(f, std::ios::binary | std::ios::trunc) << "not an HDF5 file any more";
  try {
    write_flow_outputs(
        info, [](size_t) -> const TrajectoryFlow& { throw std::logic_error("not reached"); }, {});
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind(f + ": cannot open as HDF5 (", 0), 0u) << m;
    EXPECT_GT(m.size(), f.size() + 26) << m;  // something of HDF5's inside the parentheses
  }
}

TEST(FlowJob, MissingGroundTruthForOracleIsNamed) {
  TempDir d;
  data::Trajectory t = synthetic(1, 4);
  t.gt_flow.clear();
  data::write_trajectory_file((d.path() / "a.hdf5").string(), {}, {t});
  JobOptions o = options(1, 2);
  o.settings.estimator = "oracle";
  const JobReport rep = run_flow_job(d.path().string(), o);
  ASSERT_EQ(rep.failed.size(), 1u);
  EXPECT_NE(rep.failed[0].second.find("a.hdf5"), std::string::npos) << rep.failed[0].second;
  EXPECT_NE(rep.failed[0].second.find("gt_flow"), std::string::npos) << rep.failed[0].second;
}

// A synthetic trajectory with its renders stored (obs_render at 2x: 64 px frames, so the
// renders are chunked by 5 frames and T = 7 leaves a partial last chunk).
data::Trajectory with_renders(uint64_t seed, int T) {
  SyntheticOptions o;
  o.seed = seed;
  o.T = T;
  o.size = 32;
  o.sprite = 6;
  o.scale = 2;
  std::vector<cv::Mat> render;
  data::Trajectory t = make_synthetic_trajectory(o, &render);
  t.render_size = 64;
  for (const cv::Mat& r : render) t.obs_render.insert(t.obs_render.end(), r.datastart, r.dataend);
  return t;
}

TEST(FlowJob, RendersReadByChunksEqualLaofDataRead) {
  TempDir d;
  FlowSettings s = settings();
  s.scale = 0;
  for (int gzip : {4, 0}) {  // deflate, and no filter at all
    const fs::path f = d.path() / ("r" + std::to_string(gzip) + ".hdf5");
    data::WriteOptions w;
    w.gzip_level = gzip;
    data::write_trajectory_file(f.string(), {}, {with_renders(1, 7), with_renders(2, 5)}, w);
    const FlowSourceReader r(f.string(), s);
    for (const char* g : {"demo1", "demo2"}) {
      const data::Trajectory want = data::read_trajectory(f.string(), g);
      ASSERT_FALSE(want.obs_render.empty());
      const data::Trajectory fresh = r.read(g);
      EXPECT_EQ(fresh.obs_render, want.obs_render) << g << " gzip " << gzip;
      EXPECT_EQ(fresh.render_size, 64);
      EXPECT_EQ(fresh.obs, want.obs);
      // recycled buffers: the same size (reused as it is), bigger and smaller
      for (size_t n : {want.obs_render.size(), want.obs_render.size() + 999, size_t{10}}) {
        const data::Trajectory again = r.read(g, std::vector<uint8_t>(n, 0xab));
        EXPECT_EQ(again.obs_render, want.obs_render) << g << " gzip " << gzip << " buffer " << n;
      }
    }
    // scale 1 asks for no renders
    FlowSettings s1 = s;
    s1.scale = 1;
    EXPECT_TRUE(FlowSourceReader(f.string(), s1).read("demo1").obs_render.empty());
  }
}

TEST(FlowJob, CorruptRenderChunksAreReportedByName) {
  TempDir d;
  const fs::path f = d.path() / "bad.hdf5";
  data::write_trajectory_file(f.string(), {}, {with_renders(1, 7), with_renders(2, 7)});
  {
    std::fstream io(f, std::ios::in | std::ios::out | std::ios::binary);
    const auto size = static_cast<std::streamoff>(fs::file_size(f));
    for (std::streamoff at : {size / 2, size * 3 / 4}) {  // inside the renders, the bulk
      io.seekp(at);
      const std::string junk(64, '\x5a');
      io.write(junk.data(), static_cast<std::streamsize>(junk.size()));
    }
  }
  JobOptions o = options(1, 2);
  o.settings.scale = 0;
  const JobReport rep = run_flow_job(d.path().string(), o);
  ASSERT_EQ(rep.failed.size(), 1u);
  EXPECT_NE(rep.failed[0].second.find("bad.hdf5"), std::string::npos) << rep.failed[0].second;
}

// The colour work (flow -> RGB, mask) runs on other threads than the estimators, or on the
// estimators' own threads when the colour threads are busy; none of it changes the outputs.
TEST(FlowJob, ColourThreadsDoNotChangeTheResult) {
  const std::vector<std::vector<data::Trajectory>> trajs{
      {with_renders(1, 7), with_renders(2, 5), with_renders(3, 6)},
      {with_renders(4, 7), with_renders(5, 2)}};
  for (const char* est : {"dis-ultrafast", "diff"}) {
    JobOptions base = options(1, 2);
    base.settings.estimator = est;
    base.settings.scale = 0;
    FlowPipeline p(base.settings);
    std::vector<std::vector<TrajectoryFlow>> want;
    for (const auto& file : trajs) {
      want.emplace_back();
      for (const auto& t : file) want.back().push_back(p.run(t));
    }
    for (const auto& [threads, colour, chunk] :
         std::vector<std::tuple<int, int, int>>{{1, 0, 2}, {1, 1, 1}, {2, 3, 2}, {1, -1, 5}}) {
      TempDir d;
      for (size_t f = 0; f < trajs.size(); ++f)
        data::write_trajectory_file((d.path() / ("f" + std::to_string(f) + ".hdf5")).string(), {},
                                    trajs[f]);
      JobOptions o = base;
      o.threads = threads;
      o.colour_threads = colour;
      o.chunk = chunk;
      const JobReport rep = run_flow_job(d.path().string(), o);
      ASSERT_TRUE(rep.failed.empty()) << rep.failed[0].second;
      EXPECT_EQ(rep.written, 2);
      for (size_t f = 0; f < trajs.size(); ++f) {
        const Outputs got = read_outputs(d.path() / ("f" + std::to_string(f) + ".hdf5"));
        ASSERT_EQ(got.of.size(), want[f].size());
        for (size_t i = 0; i < want[f].size(); ++i) {
          const std::string at = std::string(est) + " threads " + std::to_string(threads) +
                                 " colour " + std::to_string(colour) + " chunk " +
                                 std::to_string(chunk) + " file " + std::to_string(f) + " traj " +
                                 std::to_string(i);
          EXPECT_EQ(got.of[i], want[f][i].obs_of) << at;
          EXPECT_EQ(got.sam[i], want[f][i].obs_sam) << at;
          EXPECT_EQ(got.nums[i], want[f][i].mask_nums) << at;
        }
      }
    }
  }
}

}  // namespace
}  // namespace laof::flow
