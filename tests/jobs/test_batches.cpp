// Dataset-backed batches: the labelled subset by trajectory, the alternating schedule of the
// *_action methods, clear errors for missing data.
// GCC 12 at -O3 reports a null dereference inside make_trajectory's vector::resize that cannot
// happen (see tests/data/paper_layout_util.h); the warning is off for this file.
#pragma GCC diagnostic ignored "-Wnull-dereference"

#include <gtest/gtest.h>

#include <set>

#include "common/temp_dir.h"
#include "data/trajectory_file.h"
#include "data_test_util.h"
#include "jobs/dataset_batches.h"
#include "jobs_test_util.h"

namespace laof::jobs {
namespace {

TEST(Labelled, WholeTrajectoriesCoveringTheRatio) {
  const std::vector<int64_t> w = {100, 50, 0, 200, 10, 40, 100, 500};  // 1000 windows
  for (double r : {0.001, 0.01, 0.05, 0.2, 0.5, 1.0}) {
    const std::vector<size_t> l = choose_labelled(w, r, 7);
    ASSERT_FALSE(l.empty()) << r;
    int64_t have = 0;
    for (size_t i : l) {
      EXPECT_GT(w[i], 0) << "an empty trajectory was chosen";
      have += w[i];
    }
    EXPECT_GE(have, static_cast<int64_t>(r * 1000 - 1e-9)) << r;
    EXPECT_EQ(l, choose_labelled(w, r, 7)) << "not deterministic";
  }
  EXPECT_EQ(choose_labelled(w, 1.0, 7).size(), 7u);  // every non-empty trajectory
  EXPECT_TRUE(choose_labelled(w, 0.0, 7).empty());
  // Another seed, another subset (for some ratio).
  bool differs = false;
  for (uint64_t s = 1; s < 6; ++s)
    differs |= choose_labelled(w, 0.1, s) != choose_labelled(w, 0.1, 7);
  EXPECT_TRUE(differs);
}

TEST(Batches, ActionMethodsAlternateLabelledAndUnlabelledSteps) {
  const std::string& dir = test::tiny_fish();
  TrainingSetup s =
      training_setup(parse_spec("training { data { dataset_dir: \"" + dir +
                                "\" } steps: 10 action_ratio: 0.05 "
                                "model { method: \"laof_action\" image_size: 16 } }"));
  BatchData data(s);
  ASSERT_FALSE(data.labelled_trajectories().empty());
  EXPECT_GE(data.windows(Pool::kLabelled), static_cast<int64_t>(0.05 * data.windows(Pool::kAll)));
  EXPECT_LT(data.windows(Pool::kLabelled), data.windows(Pool::kAll));
  const std::set<size_t> lab(data.labelled_trajectories().begin(),
                             data.labelled_trajectories().end());
  std::set<size_t> unlabelled_seen;
  for (int64_t step = 0; step < 8; ++step) {
    const methods::Batch b = data.batch(step, 1, 16);
    EXPECT_EQ(b.labelled, step % 2 == 0) << step;
    ASSERT_EQ(b.size(), 16);
    EXPECT_EQ(b.actions.size(), 16u);
    if (step % 2 == 1) {
      ASSERT_TRUE(b.flow.defined()) << "unlabelled batches carry the flow target";
      for (const auto& w : data.choose(Pool::kAll, static_cast<uint64_t>(step), 1, 16))
        unlabelled_seen.insert(w.traj);
    }
  }
  // Unlabelled batches draw from every trajectory, not only the labelled ones.
  bool outside = false;
  for (size_t t : unlabelled_seen) outside |= lab.count(t) == 0;
  EXPECT_TRUE(outside);
  // The same (step, shard) gives the same batch: the data of a shard is a pure function.
  const methods::Batch a = data.batch(5, 2, 8), b = data.batch(5, 2, 8);
  for (int64_t i = 0; i < a.obs_t.size(); ++i) ASSERT_EQ(a.obs_t[i], b.obs_t[i]);
  EXPECT_EQ(a.actions, b.actions);
}

// At action_ratio 1 and for the supervised ceiling every step is labelled, drawn from the
// labelled pool, which then holds every training window.
TEST(Batches, EveryStepLabelledAtRatioOneAndForSupervised) {
  const std::string& dir = test::tiny_fish();
  for (const char* method : {"laof_action", "supervised"}) {
    const std::string ratio = std::string(method) == "supervised" ? "" : "action_ratio: 1 ";
    BatchData data(training_setup(parse_spec("training { data { dataset_dir: \"" + dir +
                                             "\" } steps: 10 " + ratio + "model { method: \"" +
                                             method + "\" image_size: 16 } }")));
    EXPECT_EQ(data.windows(Pool::kLabelled), data.windows(Pool::kAll)) << method;
    for (int64_t step = 0; step < 4; ++step) EXPECT_TRUE(data.batch(step, 0, 4).labelled) << method;
  }
}

// Probe v2's windows: the fit set holds only windows of training trajectories outside the
// labelled subset, no window twice; the scored set is every test window, each once. The two
// come from different splits, so no window (and no trajectory) is in both.
TEST(Batches, ProbeWindowsAreDistinctAndDisjoint) {
  const std::string& dir = test::tiny_fish();
  BatchData data(training_setup(parse_spec("training { data { dataset_dir: \"" + dir +
                                           "\" } steps: 1 action_ratio: 0.2 "
                                           "model { method: \"laof_action\" image_size: 16 } }")));
  const std::set<size_t> lab(data.labelled_trajectories().begin(),
                             data.labelled_trajectories().end());
  ASSERT_FALSE(lab.empty());
  const std::vector<data::Window> all = data.probe_fit_windows(1000000, 1);
  const std::vector<data::Window> some = data.probe_fit_windows(100, 1);
  ASSERT_EQ(some.size(), 100u);
  std::set<std::pair<size_t, int>> seen;
  for (const auto& w : all) {
    EXPECT_EQ(lab.count(w.traj), 0u) << "fit window of a labelled trajectory";
    EXPECT_TRUE(seen.insert({w.traj, w.t}).second) << "fit window twice";
  }
  for (const auto& w : some) EXPECT_EQ(seen.count({w.traj, w.t}), 1u);
  std::set<std::pair<size_t, int>> some_set;
  for (const auto& w : some) some_set.insert({w.traj, w.t});
  EXPECT_EQ(some_set.size(), 100u) << "drawn with replacement";
  EXPECT_LT(static_cast<int64_t>(all.size()), data.windows(Pool::kAll))
      << "labelled windows were not excluded";
  const std::vector<data::Window> test = data.distinct_windows(Pool::kTest, 0, 7);
  EXPECT_EQ(static_cast<int64_t>(test.size()), data.windows(Pool::kTest));
  std::set<std::pair<size_t, int>> tseen;
  for (const auto& w : test) EXPECT_TRUE(tseen.insert({w.traj, w.t}).second);
  // The test split's trajectories are other files' than the training split's.
  std::set<std::string> train_groups, test_groups;
  for (const auto& t : data.dataset().trajectories("train"))
    train_groups.insert(std::to_string(t.file) + "/" + t.group);
  for (const auto& t : data.dataset().trajectories("test"))
    test_groups.insert(std::to_string(t.file) + "/" + t.group);
  for (const auto& g : test_groups) EXPECT_EQ(train_groups.count(g), 0u) << g;
}

// A trajectory of one frame has no window, so no labelled subset holds it. With every
// trajectory that has a window labelled (the supervised ceiling, action_ratio 1) the probe
// fits on every training window; leap's data has such trajectories (a frog that dies on its
// first step), and the probe used to find its fit set empty there.
TEST(Batches, ProbeFitsOnEveryWindowWhenEveryWindowedTrajectoryIsLabelled) {
  const laof::test::TempDir tmp;
  const std::string d = tmp.path().string();
  std::vector<data::Trajectory> ts;
  for (int k = 1; k <= 16; ++k)
    ts.push_back(data::test::make_trajectory(k, k % 4 == 0 ? 1 : 12, 8, 8, false, false, 3));
  data::write_trajectory_file(d + "/short.hdf5", {}, ts);
  const std::string head =
      "training { data { dataset_dir: \"" + d + "\" test_fraction: 0.25 split_seed: 1 } steps: 1 ";
  const std::string model = " model { image_size: 8 impala_channels: [8, 16, 16] method: ";
  BatchData all(training_setup(parse_spec(head + model + "\"supervised\" } }")));
  ASSERT_EQ(all.windows(Pool::kLabelled), all.windows(Pool::kAll));
  EXPECT_EQ(static_cast<int64_t>(all.probe_fit_windows(1000000, 1).size()),
            all.windows(Pool::kAll));
  BatchData some(training_setup(parse_spec(head + "action_ratio: 0.2" + model + "\"lapo\" } }")));
  const std::set<size_t> lab(some.labelled_trajectories().begin(),
                             some.labelled_trajectories().end());
  const std::vector<data::Window> fit = some.probe_fit_windows(1000000, 1);
  ASSERT_FALSE(fit.empty());
  EXPECT_LT(static_cast<int64_t>(fit.size()), some.windows(Pool::kAll));
  for (const auto& w : fit) EXPECT_EQ(lab.count(w.traj), 0u) << "fit window of a labelled one";
}

TEST(Batches, MismatchedImageSizeAndMissingFlowAreClearErrors) {
  const std::string& dir = test::tiny_fish();
  auto message = [&](const std::string& extra) -> std::string {
    try {
      BatchData d(training_setup(
          parse_spec("training { data { dataset_dir: \"" + dir + "\" " + extra +
                     " } steps: 1 model { image_size: " + (extra.empty() ? "32" : "16") + " } }")));
    } catch (const std::exception& e) {
      return e.what();
    }
    return "";
  };
  const std::string size = message("");
  EXPECT_NE(size.find("image_size 32"), std::string::npos) << size;
  EXPECT_NE(size.find(dir), std::string::npos) << size;
  const std::string missing = message("train_split: \"nosuch\"");
  EXPECT_NE(missing.find("nosuch"), std::string::npos) << missing;
}

TEST(Batches, MissingFlowFieldNamesTheFieldAndTheFix) {
  const std::string d = test::temp_dir("noflow");
  envs::GenerateOptions g;
  g.env = "fish";
  g.knobs.obs_size = 16;
  g.knobs.max_steps = 20;
  g.episodes = 4;
  g.out_dir = d;
  g.level_episodes = 0;
  envs::generate_dataset(g);
  std::string e;
  try {
    BatchData b(training_setup(parse_spec("training { data { dataset_dir: \"" + d +
                                          "\" } steps: 1 model { method: \"laof\" "
                                          "image_size: 16 } }")));
  } catch (const std::exception& x) {
    e = x.what();
  }
  EXPECT_NE(e.find("obs_sam"), std::string::npos) << e;
  EXPECT_NE(e.find("laof flow extract"), std::string::npos) << e;
  // lapo has no flow loss and trains on the same dataset.
  EXPECT_NO_THROW(BatchData(training_setup(parse_spec("training { data { dataset_dir: \"" + d +
                                                      "\" } steps: 1 model { method: \"lapo\" "
                                                      "image_size: 16 } }"))));
  std::filesystem::remove_all(d);
}

}  // namespace
}  // namespace laof::jobs
