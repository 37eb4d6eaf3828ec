// Training on the authors' own data (issue 19, item 10): one file in their layout with 15
// Procgen actions and no split. The action count comes from the data (or model.num_actions),
// the file is split by trajectory (on disk, as `laof dataset split` writes it, or in memory
// with data.test_fraction), and a short job trains end to end with a probe on test windows.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "common/error_of.h"
#include "data/dataset.h"
#include "jobs/dataset_batches.h"
#include "jobs/run.h"
#include "jobs_test_util.h"
#include "paper_layout_util.h"

namespace laof::jobs {

using laof::test::error_of;

namespace {

namespace fs = std::filesystem;

test::TinyFishCleanup cleanup;

// bigfish.hdf5: 10 trajectories demo1..demo10 of 16 px frames, T = 14 + k, labels 0..14.
std::string paper_dir(const std::string& name) {
  const std::string d = test::temp_dir(name);
  fs::create_directories(d);
  data::test::PaperLayout l;
  l.size = 16;
  l.num_actions = 15;
  data::test::paper_file(d + "/bigfish.hdf5", {1, 2, 3, 4, 5, 6, 7, 8, 9, 10}, l, 14);
  return d;
}

proto::JobSpec paper_job(const std::string& dir, const std::string& extra_data,
                         const std::string& extra_model = "") {
  return parse_spec("name: \"paper\" training { data { dataset_dir: \"" + dir + "\" " + extra_data +
                    " } model { method: \"laom_action\" image_size: 16 impala_channels: [4, 8, 8] "
                    "impala_features: 32 unet_base: 4 " +
                    extra_model +
                    " } steps: 4 batch_size: 8 micro_shards: 2 action_ratio: 0.3 "
                    "optim { lr: 1e-3 } probe { steps: 40 samples: 64 } distill { steps: 0 } }");
}

TEST(PaperData, FifteenActionFileSplitInMemoryTrainsEndToEnd) {
  const std::string dir = paper_dir("paper_mem");
  const proto::JobSpec spec = paper_job(dir, "test_fraction: 0.3 split_seed: 4");
  {
    const TrainingRun run(training_setup(spec));
    EXPECT_EQ(run.setup.model.num_actions, 15) << "the count reaches the model";
    EXPECT_EQ(run.data->action_count().source, "the largest label + 1");
    EXPECT_EQ(run.data->dataset().trajectories("test").size(), 3u);
    EXPECT_GT(run.data->windows(Pool::kTest), 0);
  }
  RunOptions o;
  o.out_dir = dir + "/run";
  const proto::RunSummary s = run_training_job(spec, o);
  EXPECT_GT(s.test_windows(), 0);
  ASSERT_EQ(s.probe_size(), 1);
  EXPECT_GT(s.probe(0).n_held_out(), 0);
  EXPECT_GT(s.probe(0).n_fit(), 0);
  // The same split written to disk (what `laof dataset split DIR --test-fraction 0.3 --seed
  // 4` writes) trains to bitwise the same parameters without data.test_fraction.
  data::write_manifest(dir, data::split_by_trajectory(data::Dataset::open(dir).manifest(), 0.3, 4));
  RunOptions d;
  d.out_dir = dir + "/run-disk";
  const proto::RunSummary sd = run_training_job(paper_job(dir, ""), d);
  EXPECT_EQ(sd.test_windows(), s.test_windows());
  EXPECT_EQ(sd.params_sha256(), s.params_sha256());
  // Now the dataset has a split: data.test_fraction is refused, not silently ignored.
  EXPECT_NE(
      error_of([&] { TrainingRun r(training_setup(spec)); }).find("remove data.test_fraction"),
      std::string::npos);
  fs::remove_all(dir);
}

TEST(PaperData, ActionCountFromTheSpecAndLabelsOutsideIt) {
  const std::string dir = paper_dir("paper_count");
  {
    const TrainingRun run(training_setup(paper_job(dir, "test_fraction: 0.3", "num_actions: 20")));
    EXPECT_EQ(run.setup.model.num_actions, 20);
    EXPECT_EQ(run.data->action_count().source, "model.num_actions");
  }
  const std::string e = error_of([&] {
    TrainingRun r(training_setup(paper_job(dir, "test_fraction: 0.3", "num_actions: 12")));
  });
  for (const char* part :
       {"bigfish.hdf5", "group 'demo", "field 'ta', index", "outside 0..11", "model.num_actions"})
    EXPECT_NE(e.find(part), std::string::npos) << part << " in: " << e;
  EXPECT_NE(error_of([] {
              training_setup(paper_job("/d", "", "num_actions: -1"));
            }).find("model.num_actions"),
            std::string::npos);
  EXPECT_NE(error_of([] {
              training_setup(paper_job("/d", "test_fraction: 1"));
            }).find("data.test_fraction"),
            std::string::npos);
  fs::remove_all(dir);
}

TEST(PaperData, WithoutASplitTheProbeSaysHowToMakeOne) {
  const std::string dir = paper_dir("paper_nosplit");
  TrainingRun run(training_setup(paper_job(dir, "")));
  EXPECT_EQ(run.data->windows(Pool::kTest), 0);
  const std::string e = error_of([&] { run.data->read(Pool::kTest, {}); });
  EXPECT_NE(e.find("laof dataset split"), std::string::npos) << e;
  EXPECT_NE(e.find("data.test_fraction"), std::string::npos) << e;
  fs::remove_all(dir);
}

TEST(PaperData, OurTasksKeepTheirNineActions) {
  proto::JobSpec spec = parse_spec("training { data { dataset_dir: \"" + test::tiny_fish() +
                                   "\" } model { method: \"lapo\" image_size: 16 "
                                   "impala_channels: [4, 8, 8] impala_features: 32 unet_base: 4 }"
                                   " steps: 1 batch_size: 4 micro_shards: 2 }");
  const TrainingRun run(training_setup(spec));
  EXPECT_EQ(run.setup.model.num_actions, 9);
  EXPECT_EQ(run.data->action_count().source, "task fish");
}

}  // namespace
}  // namespace laof::jobs
