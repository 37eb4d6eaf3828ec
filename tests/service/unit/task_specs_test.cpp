// Flow and dataset job specs as tasks (jobs/task_specs.h), without DDS or files.
#include "jobs/task_specs.h"

#include <gtest/gtest.h>

#include "common/error_of.h"
#include "coordinator/journal.h"
#include "jobs/job_spec.h"

namespace laof::service {

using laof::test::error_of;

namespace {

proto::JobSpec spec(const std::string& text) {
  return jobs::parse_spec(text);
}

TEST(TaskSpecs, DatasetJobTranslatesToTheGeneratorsOptions) {
  const proto::JobSpec s = spec(
      "dataset { env: \"fish\" episodes: 10 seed: 4 out_dir: \"/d\" knobs { key: \"obs_size\" "
      "value: \"16\" } test_fraction: 0.2 levels: 0 chunk: 4 }");
  const envs::GenerateOptions o = jobs::generate_options(s.dataset());
  EXPECT_EQ(o.env, "fish");
  EXPECT_EQ(o.episodes, 10);
  EXPECT_EQ(o.seed, 4u);
  EXPECT_EQ(o.knobs.obs_size, 16);
  EXPECT_EQ(o.test_fraction, 0.2);  // a double: the same value as --test-fraction 0.2
  EXPECT_EQ(o.epsilon, 0.1);        // unset: the command's default
  EXPECT_EQ(o.level_episodes, 0);
  EXPECT_EQ(o.episodes_per_file, 32);
  EXPECT_EQ(jobs::dataset_tasks(s.dataset()), 3);
  EXPECT_EQ(jobs::dataset_task_episodes(s.dataset(), 0), std::make_pair(0, 4));
  EXPECT_EQ(jobs::dataset_task_episodes(s.dataset(), 2), std::make_pair(8, 10));
  EXPECT_THROW(jobs::dataset_task_episodes(s.dataset(), 3), std::invalid_argument);
}

TEST(TaskSpecs, DatasetJobStickyRandomActions) {
  const auto opts = [](const std::string& extra) {
    return jobs::generate_options(
        spec("dataset { env: \"fish\" episodes: 2 out_dir: \"/d\" " + extra + " }").dataset());
  };
  EXPECT_EQ(opts("").sticky_p, 0.0);  // unset: off, the command's defaults
  EXPECT_EQ(opts("").sticky_mean, 8.0);
  const envs::GenerateOptions o = opts("sticky_p: 0.3 sticky_mean: 4");
  EXPECT_EQ(o.sticky_p, 0.3);
  EXPECT_EQ(o.sticky_mean, 4.0);
  // Parts recorded with another setting are not reused.
  EXPECT_NE(jobs::dataset_part_stamp(o), jobs::dataset_part_stamp(opts("")));
  EXPECT_EQ(jobs::dataset_part_stamp(opts("")), jobs::dataset_part_stamp(opts("sticky_p: 0")));
  EXPECT_NE(error_of([&] { opts("sticky_p: 1.5"); }).find("dataset.sticky_p"), std::string::npos);
  EXPECT_NE(error_of([&] { opts("sticky_mean: 0.5"); }).find("dataset.sticky_mean"),
            std::string::npos);
}

TEST(TaskSpecs, InvalidDatasetAndFlowJobsNameTheField) {
  EXPECT_NE(error_of([] {
              jobs::generate_options(
                  spec("dataset { env: \"nosuch\" episodes: 1 out_dir: \"d\" }").dataset());
            }).find("dataset.env"),
            std::string::npos);
  EXPECT_NE(
      error_of([] {
        jobs::generate_options(spec("dataset { env: \"fish\" episodes: 1 out_dir: \"d\" knobs { "
                                    "key: \"nosuch\" value: \"1\" } }")
                                   .dataset());
      }).find("dataset.knobs"),
      std::string::npos);
  EXPECT_NE(error_of([] {
              jobs::generate_options(
                  spec("dataset { env: \"fish\" episodes: 0 out_dir: \"d\" }").dataset());
            }).find("dataset.episodes"),
            std::string::npos);
  EXPECT_NE(error_of([] {
              jobs::check_flow_job(spec("flow { sigma: 0.1 }").flow());
            }).find("flow.dataset_dir"),
            std::string::npos);
  EXPECT_NE(
      error_of([] {
        jobs::check_flow_job(spec("flow { dataset_dir: \"d\" estimator: \"nosuch\" }").flow());
      }).find("flow:"),
      std::string::npos);
  // No manifest to take the task's sigma from: it is required.
  EXPECT_NE(error_of([] {
              jobs::flow_settings(spec("flow { dataset_dir: \"/nonexistent\" }").flow());
            }).find("flow.sigma is required"),
            std::string::npos);
}

TEST(TaskSpecs, FlowSigmaIsTheDecimalWritten) {
  const flow::FlowSettings s = jobs::flow_settings(
      spec("flow { dataset_dir: \"/nonexistent\" sigma: 0.05 mask: \"none\" }").flow());
  EXPECT_EQ(s.sigma, 0.05);  // as `laof flow extract --sigma 0.05`, not float(0.05)
  EXPECT_EQ(s.mask, "none");
  EXPECT_EQ(s.estimator, "dis-medium");
}

TEST(TaskSpecs, JournalKeepsResultsOfJobsWithoutParameters) {
  const JournalState st = replay_journal(
      "submitted 1 1700000000000 r\nstate running\ntask flow_part 1000001 w1\n"
      "result 5 0 - -\nstate done\n");
  EXPECT_TRUE(st.skipped.empty());
  EXPECT_TRUE(st.has_result);
  EXPECT_EQ(st.result_steps, 5);
  EXPECT_EQ(st.result_sha, "");
  EXPECT_TRUE(st.tasks_done.count({TaskKind::kFlowPart, 1000001}));
}

}  // namespace
}  // namespace laof::service
