// Training windows: never across a trajectory boundary, reproducible per (seed, step, shard),
// a shard reads only its trajectories, and small caches stream.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <set>

#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "data/window_reader.h"
#include "data_test_util.h"

namespace laof::data {
namespace {

using test::TempDir;
constexpr int kH = 8, kW = 8;
constexpr size_t kFrame = kH * kW * 3;

// A dataset of `n` trajectories of lengths 2 + 3*i % 11, `per_file` per file, with manifest.
// Trajectory 3 concatenates two episodes (done = 1 in the middle).
Dataset make_dataset(const TempDir& tmp, int n, int per_file, bool flow) {
  Manifest m;
  m.env = "synthetic";
  m.seed = 1;
  int id = 0;
  for (int f = 0; id < n; ++f) {
    ManifestFile mf;
    mf.path = "train-" + std::to_string(f) + ".hdf5";
    mf.split = "train";
    TrajectoryFileWriter w(tmp.file(mf.path));
    for (int k = 0; k < per_file && id < n; ++k, ++id) {
      Trajectory t = test::make_trajectory(id, 2 + (3 * id) % 11, kH, kW, false, flow, 4);
      if (id == 3) t.done[static_cast<size_t>(t.T / 2)] = 1;
      TrajectoryRef r;
      r.file = static_cast<size_t>(f);
      r.group = w.add(t);
      r.T = t.T;
      mf.trajectories.push_back(r);
    }
    w.commit({});
    m.files.push_back(mf);
  }
  write_manifest(tmp.path().string(), m);
  return Dataset::open(tmp.path().string());
}

int traj_of(const uint8_t* frame) {
  return frame[0];
}
int t_of(const uint8_t* frame) {
  return frame[1] + 256 * frame[2];
}

TEST(WindowReader, WindowsNeverCrossTrajectoryOrEpisodeBoundaries) {
  TempDir tmp;
  const Dataset ds = make_dataset(tmp, 12, 5, true);
  WindowReader r(ds, {});
  // Every window, enumerated.
  const Trajectory t3 = ds.read(ds.trajectories()[3], kSmallFields);
  int64_t expected = 0;
  for (const TrajectoryRef& t : ds.trajectories()) expected += t.T - 1;
  EXPECT_EQ(r.num_windows(), expected - 1) << "trajectory 3 loses the window over its inner done";
  for (int64_t i = 0; i < r.num_windows(); ++i) {
    const Window w = r.window_at(i);
    ASSERT_LT(w.t + 1, r.trajectories()[w.traj].T);
    if (w.traj == 3) {
      ASSERT_EQ(t3.done[static_cast<size_t>(w.t)], 0);
    }
  }
  // Random batches: o_t+1 is the next frame of the same trajectory, a_t and the flow target
  // are those of t.
  for (uint64_t step = 0; step < 20; ++step) {
    const WindowBatch b = r.batch(step, 0, 32);
    ASSERT_EQ(b.n, 32);
    ASSERT_TRUE(b.has_flow);
    for (int i = 0; i < b.n; ++i) {
      const uint8_t* o0 = b.obs0.data() + static_cast<size_t>(i) * kFrame;
      const uint8_t* o1 = b.obs1.data() + static_cast<size_t>(i) * kFrame;
      ASSERT_EQ(traj_of(o0), traj_of(o1));
      ASSERT_EQ(t_of(o1), t_of(o0) + 1);
      ASSERT_EQ(static_cast<size_t>(traj_of(o0)), b.windows[static_cast<size_t>(i)].traj);
      ASSERT_EQ(t_of(o0), b.windows[static_cast<size_t>(i)].t);
      const Trajectory full = ds.read(ds.trajectories()[static_cast<size_t>(traj_of(o0))]);
      ASSERT_EQ(b.ta[static_cast<size_t>(i)], full.ta[static_cast<size_t>(t_of(o0))]);
      ASSERT_TRUE(
          std::equal(o0, o0 + kFrame, full.obs.begin() + static_cast<long>(t_of(o0) * kFrame)));
      ASSERT_TRUE(std::equal(b.flow.begin() + static_cast<long>(i * kFrame),
                             b.flow.begin() + static_cast<long>((i + 1) * kFrame),
                             full.obs_sam.begin() + static_cast<long>(t_of(o0) * kFrame)));
    }
  }
}

TEST(WindowReader, SameSeedStepShardGiveTheSameWindows) {
  TempDir tmp;
  const Dataset ds = make_dataset(tmp, 12, 4, false);
  WindowOptions o;
  o.seed = 5;
  o.flow_field = "";
  WindowReader a(ds, o), b(ds, o);
  (void)b.batch(3, 0, 50);  // a different history does not matter
  EXPECT_EQ(a.choose(7, 1, 64), b.choose(7, 1, 64));
  EXPECT_EQ(a.batch(7, 1, 16).obs0, b.batch(7, 1, 16).obs0);
  EXPECT_NE(a.choose(7, 1, 64), a.choose(8, 1, 64));
  EXPECT_NE(a.choose(7, 1, 64), a.choose(7, 2, 64));
  o.seed = 6;
  WindowReader c(ds, o);
  EXPECT_NE(a.choose(7, 1, 64), c.choose(7, 1, 64));
  // Roughly uniform over windows: every window is drawn in 20k draws.
  std::set<std::pair<size_t, int>> seen;
  for (uint64_t s = 0; s < 200; ++s)
    for (const Window& w : a.choose(s, 0, 100)) seen.emplace(w.traj, w.t);
  EXPECT_EQ(static_cast<int64_t>(seen.size()), a.num_windows());
}

TEST(WindowReader, ShardsReadOnlyTheirTrajectories) {
  TempDir tmp;
  const Dataset ds = make_dataset(tmp, 9, 1, false);  // one trajectory per file
  const auto all = ds.trajectories("train");
  std::set<std::string> owners;
  for (int s = 0; s < 3; ++s) {
    WindowOptions o;
    o.flow_field = "";
    o.shard = s;
    o.num_shards = 3;
    WindowReader r(ds, o);
    ASSERT_EQ(r.trajectories().size(), 3u);
    for (uint64_t step = 0; step < 10; ++step) (void)r.batch(step, 0, 8);
    std::set<std::pair<std::string, std::string>> mine;
    for (size_t i = 3 * static_cast<size_t>(s); i < 3 * static_cast<size_t>(s) + 3; ++i)
      mine.emplace(ds.path_of(all[i]), all[i].group);
    for (const auto& t : r.touched())
      EXPECT_TRUE(mine.count(t)) << "shard " << s << " read " << t.first;
    for (const auto& t : r.touched()) owners.insert(t.first);
  }
  EXPECT_EQ(owners.size(), 9u);
  // Destroy the other shards' files: shard 1 still works.
  for (size_t i = 0; i < all.size(); ++i)
    if (i < 3 || i >= 6) std::filesystem::resize_file(ds.path_of(all[i]), 100);
  WindowOptions o;
  o.flow_field = "";
  o.shard = 1;
  o.num_shards = 3;
  WindowReader r(ds, o);
  EXPECT_NO_THROW((void)r.batch(0, 0, 32));
  o.shard = 0;
  EXPECT_THROW(WindowReader(ds, o), std::runtime_error);
}

TEST(WindowReader, TinyCacheStreamsTheSameData) {
  TempDir tmp;
  const Dataset ds = make_dataset(tmp, 6, 3, true);
  WindowOptions big, tiny, none;
  tiny.cache_bytes = 2 * 12 * kFrame;  // about one trajectory: LRU evictions
  none.cache_bytes = 0;                // every window read with hyperslabs
  WindowReader a(ds, big), b(ds, tiny), c(ds, none);
  for (uint64_t s = 0; s < 10; ++s) {
    const WindowBatch x = a.batch(s, 0, 16), y = b.batch(s, 0, 16), z = c.batch(s, 0, 16);
    ASSERT_EQ(x.obs0, y.obs0);
    ASSERT_EQ(x.obs1, z.obs1);
    ASSERT_EQ(x.flow, z.flow);
    ASSERT_EQ(x.ta, z.ta);
  }
  EXPECT_LE(b.cached_bytes(), tiny.cache_bytes);
  EXPECT_EQ(c.cached_bytes(), 0);
  EXPECT_GT(a.cache_hits(), 0);
}

TEST(WindowReader, ContinuousActionsAndBadOptions) {
  TempDir tmp;
  write_trajectory_file(tmp.file("train-0.hdf5"), {},
                        {test::make_trajectory(0, 5, kH, kW, true, false, 1),
                         test::make_trajectory(1, 7, kH, kW, true, false, 1)});
  const Dataset ds = Dataset::open(tmp.path().string());  // scanned
  WindowOptions o;
  WindowReader r(ds, o);
  EXPECT_EQ(r.action_dim(), 3);
  const WindowBatch b = r.batch(0, 0, 4);
  EXPECT_FALSE(b.has_flow) << "no obs_sam in these files";
  EXPECT_EQ(b.actions.size(), 12u);
  o.require_flow = true;
  EXPECT_THROW(WindowReader(ds, o), std::runtime_error);
  o.require_flow = false;
  o.shard = 2;
  o.num_shards = 2;
  EXPECT_THROW(WindowReader(ds, o), std::invalid_argument);
  o.shard = 0;
  o.num_shards = 3;
  EXPECT_THROW(WindowReader(ds, o), std::runtime_error)
      << "2 trajectories, 3 shards: shard 0 is empty";
  o = {};
  o.split = "test";
  EXPECT_THROW(WindowReader(ds, o), std::runtime_error);
  o = {};
  o.flow_field = "gt_flow";
  EXPECT_THROW(WindowReader(ds, o), std::invalid_argument);
}

TEST(WindowReader, NetworkInputScaling) {
  const uint8_t px[2 * 2 * 3] = {0, 255, 51, 0, 0, 0, 0, 0, 0, 0, 0, 255};
  float out[12];
  to_nchw_float(px, 1, 2, 2, 3, out);
  EXPECT_FLOAT_EQ(out[0], -0.5f);        // c0, (0,0)
  EXPECT_FLOAT_EQ(out[4], 0.5f);         // c1, (0,0)
  EXPECT_FLOAT_EQ(out[8], 0.2f - 0.5f);  // c2, (0,0)
  EXPECT_FLOAT_EQ(out[11], 0.5f);        // c2, (1,1)
}

}  // namespace
}  // namespace laof::data

namespace laof::data {
namespace {

TEST(WindowReader, SubsetOfTrajectories) {
  TempDir tmp;
  const Dataset ds = make_dataset(tmp, 8, 4, false);
  WindowOptions o;
  o.flow_field = "";
  o.subset = {1, 6};
  WindowReader r(ds, o);
  ASSERT_EQ(r.trajectories().size(), 2u);
  EXPECT_EQ(r.trajectories()[1].group, ds.trajectories()[6].group);
  for (uint64_t s = 0; s < 5; ++s) {
    const WindowBatch b = r.batch(s, 0, 16);
    for (int i = 0; i < b.n; ++i) {
      const int id = traj_of(b.obs0.data() + static_cast<size_t>(i) * kFrame);
      EXPECT_TRUE(id == 1 || id == 6) << id;
    }
  }
  EXPECT_EQ(r.touched().size(), 2u);
  o.subset = {8};
  EXPECT_THROW(WindowReader(ds, o), std::invalid_argument);
}

}  // namespace
}  // namespace laof::data
