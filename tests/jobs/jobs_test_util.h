#pragma once
// A tiny dataset shared by the jobs tests: fish at 16 px with its moving distractors, flow
// from the environment's ground truth (estimator "oracle", mask "gt"), made once per process.
#include <unistd.h>

#include <filesystem>
#include <string>

#include "envs/generate.h"
#include "flow/job.h"

namespace laof::jobs::test {

inline const std::string& tiny_fish() {
  static const std::string dir = [] {
    const std::string d = (std::filesystem::temp_directory_path() /
                           ("laof_jobs_fish16_" + std::to_string(::getpid())))
                              .string();
    std::filesystem::remove_all(d);
    envs::GenerateOptions g;
    g.env = "fish";
    g.knobs.obs_size = 16;
    g.knobs.max_steps = 80;
    g.episodes = 40;
    g.seed = 3;
    g.out_dir = d;
    g.test_fraction = 0.25;
    g.level_episodes = 4;
    g.threads = 2;
    envs::generate_dataset(g);
    flow::JobOptions f;
    f.settings.estimator = "oracle";
    f.settings.mask = "gt";
    f.settings.sigma = 0.02;
    f.threads = 2;
    flow::run_flow_job(d, f);
    return d;
  }();
  return dir;
}

// Removes the dataset when the test binary exits.
struct TinyFishCleanup {
  ~TinyFishCleanup() {
    std::error_code ec;
    std::filesystem::remove_all(
        std::filesystem::temp_directory_path() / ("laof_jobs_fish16_" + std::to_string(::getpid())),
        ec);
  }
};

inline std::string temp_dir(const std::string& name) {
  const std::string d = (std::filesystem::temp_directory_path() /
                         ("laof_jobs_" + name + "_" + std::to_string(::getpid())))
                            .string();
  std::filesystem::remove_all(d);
  return d;
}

}  // namespace laof::jobs::test
