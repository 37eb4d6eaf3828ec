// HDF5 round trips, partial reads, atomic writes.
#include <gtest/gtest.h>

#include <fstream>
#include <stdexcept>

#include "data/trajectory_file.h"
#include "data_test_util.h"

namespace laof::data {
namespace {

using test::TempDir;

void expect_same(const Trajectory& a, const Trajectory& b) {
  EXPECT_EQ(a.T, b.T);
  EXPECT_EQ(a.H, b.H);
  EXPECT_EQ(a.W, b.W);
  EXPECT_EQ(a.obs, b.obs);
  EXPECT_EQ(a.ta, b.ta);
  EXPECT_EQ(a.actions, b.actions);
  EXPECT_EQ(a.action_dim, b.action_dim);
  EXPECT_EQ(a.done, b.done);
  EXPECT_EQ(a.rewards, b.rewards);
  EXPECT_EQ(a.ep_returns, b.ep_returns);
  EXPECT_EQ(a.gt_mask, b.gt_mask);
  EXPECT_EQ(a.gt_flow, b.gt_flow);  // bit-exact floats
  EXPECT_EQ(a.obs_of, b.obs_of);
  EXPECT_EQ(a.obs_sam, b.obs_sam);
  EXPECT_EQ(a.mask_nums, b.mask_nums);
  EXPECT_EQ(a.instruction, b.instruction);
  EXPECT_EQ(a.render_size, b.render_size);
  EXPECT_EQ(a.obs_render, b.obs_render);
  EXPECT_EQ(a.attributes, b.attributes);
}

TEST(TrajectoryFile, RoundTripIsExact) {
  TempDir tmp;
  std::vector<Trajectory> ts = {test::make_trajectory(1, 17, 16, 12, false, true, 5),
                                test::make_trajectory(2, 1, 16, 12, false, false, 5),
                                test::make_trajectory(3, 9, 8, 8, true, true, 5)};
  ts[1].attributes["note"] = "unicode \xc3\xa9 ok";
  ts[2].render_size = 16;
  ts[2].obs_render.assign(static_cast<size_t>(9) * 16 * 16 * 3, 7);
  const Attributes attrs = {{"env", "fish"},
                            {"knobs", "{\"obs_size\":64}"},
                            {"seed", "18446744073709551615"},
                            {"version", "1"}};
  write_trajectory_file(tmp.file("a.hdf5"), attrs, ts);
  EXPECT_EQ(tmp.listing(), std::vector<std::string>{"a.hdf5"}) << "no temporary file left";
  const TrajectoryFileReader r(tmp.file("a.hdf5"));
  EXPECT_EQ(r.groups(), (std::vector<std::string>{"demo1", "demo2", "demo3"}));
  EXPECT_EQ(r.attributes(), attrs);
  for (size_t i = 0; i < ts.size(); ++i) expect_same(ts[i], r.read(r.groups()[i]));
  // Field selection.
  const Trajectory small = r.read("demo1", kSmallFields);
  EXPECT_TRUE(small.obs.empty());
  EXPECT_TRUE(small.gt_flow.empty());
  EXPECT_EQ(small.ta, ts[0].ta);
  EXPECT_EQ(small.T, 17);
  // Metadata only.
  const GroupInfo gi = r.inspect("demo1");
  EXPECT_EQ(gi.T, 17);
  EXPECT_EQ(gi.H, 16);
  EXPECT_EQ(gi.W, 12);
  EXPECT_TRUE(gi.has("gt_flow"));
  EXPECT_TRUE(gi.has("obs_sam"));
  EXPECT_FALSE(r.inspect("demo2").has("gt_flow"));
  EXPECT_EQ(r.inspect("demo3").action_dim, 3);
  for (const DatasetInfo& d : gi.datasets) {
    if (d.name == "done") {
      EXPECT_EQ(d.dtype, "enum(int8:FALSE,TRUE)");
    }
  }
  // Partial frame reads.
  std::vector<uint8_t> two(2 * 16 * 12 * 3);
  r.read_frames("demo1", "obs", 5, 2, two.data());
  EXPECT_TRUE(std::equal(two.begin(), two.end(), ts[0].obs.begin() + 5 * 16 * 12 * 3));
  r.read_frames("demo1", "obs_sam", 16, 1, two.data());
  EXPECT_TRUE(
      std::equal(two.begin(), two.begin() + 16 * 12 * 3, ts[0].obs_sam.begin() + 16 * 16 * 12 * 3));
  EXPECT_THROW(r.read_frames("demo1", "obs", 16, 2, two.data()), std::runtime_error);
}

TEST(TrajectoryFile, RewriteKeepsNamesAndAddsFlowFields) {
  // What the flow job does: read each group, add obs_of / obs_sam / mask_nums, write the
  // whole file under a temporary name and rename it over the original.
  TempDir tmp;
  const std::string path = tmp.file("train-00000.hdf5");
  write_trajectory_file(path, {{"env", "fish"}},
                        {test::make_trajectory(1, 5, 8, 8, false, false, 1),
                         test::make_trajectory(2, 6, 8, 8, false, false, 1)});
  {
    const TrajectoryFileReader in(path);
    TrajectoryFileWriter out(path);
    for (const std::string& g : in.groups()) {
      Trajectory t = in.read(g);
      t.obs_of = t.obs;
      t.obs_sam.assign(t.obs.size(), 3);
      t.mask_nums.assign(static_cast<size_t>(t.T), 1);
      out.add(g, t);
    }
    Attributes a = in.attributes();
    a["flow_estimator"] = "oracle";
    out.commit(a);
  }
  const TrajectoryFileReader r(path);
  EXPECT_EQ(r.groups(), (std::vector<std::string>{"demo1", "demo2"}));
  EXPECT_EQ(r.attributes().at("flow_estimator"), "oracle");
  EXPECT_EQ(r.read("demo2").mask_nums.size(), 6u);
  EXPECT_EQ(tmp.listing().size(), 1u);
}

TEST(TrajectoryFile, UncommittedWriterLeavesTheOldFileAlone) {
  TempDir tmp;
  const std::string path = tmp.file("x.hdf5");
  write_trajectory_file(path, {{"v", "old"}}, {test::make_trajectory(1, 3, 4, 4, false, false, 1)});
  {
    TrajectoryFileWriter w(path);
    w.add(test::make_trajectory(2, 3, 4, 4, false, false, 1));
    EXPECT_EQ(tmp.listing().size(), 2u);  // the temporary file exists while writing
    // destroyed without commit (e.g. an exception or a killed job)
  }
  EXPECT_EQ(tmp.listing(), std::vector<std::string>{"x.hdf5"});
  EXPECT_EQ(TrajectoryFileReader(path).attributes().at("v"), "old");
}

TEST(TrajectoryFile, InvalidTrajectoriesAreRejectedBeforeWriting) {
  TempDir tmp;
  TrajectoryFileWriter w(tmp.file("bad.hdf5"));
  Trajectory t = test::make_trajectory(1, 4, 4, 4, false, false, 1);
  t.rewards.pop_back();
  try {
    w.add(t);
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("field 'rewards'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("demo1"), std::string::npos) << e.what();
  }
  t = test::make_trajectory(1, 4, 4, 4, false, false, 1);
  t.done[1] = 2;
  EXPECT_THROW(w.add(t), std::invalid_argument);
  t = test::make_trajectory(1, 4, 4, 4, false, false, 1);
  t.ta.clear();
  EXPECT_THROW(w.add(t), std::invalid_argument);
  t = test::make_trajectory(1, 4, 4, 4, false, false, 1);
  t.T = 0;
  EXPECT_THROW(w.add(t), std::invalid_argument);
}

TEST(TrajectoryFile, EpReturnsAreDerivedWhenAbsent) {
  TempDir tmp;
  Trajectory t = test::make_trajectory(1, 6, 4, 4, false, false, 2);
  t.rewards = {1, 0, 2, 0, 0, 1};
  t.ep_returns.clear();
  write_trajectory_file(tmp.file("e.hdf5"), {}, {t});
  const Trajectory back = read_trajectory(tmp.file("e.hdf5"), "demo1");
  EXPECT_EQ(back.ep_returns, std::vector<float>(6, 4.f));
}

}  // namespace
}  // namespace laof::data
