// `laof bench env [--quick] [--tasks a,b] [--levels N]`: environment throughput, one JSON
// object per line, all measured in this run on one thread (frames per second per core):
//   policy random / expert, ground truth (mask + flow) off / on, at 64 px with render scale 1,
//   and with ground truth at render scale 4 (256 px renders, as the authors' large renders);
//   "pipeline": the whole `dataset generate` path (expert, ground truth, gzip HDF5 writes).
// --levels N also measures the random and expert return levels over N episodes per task.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "clock.h"
#include "envs/env.h"
#include "envs/generate.h"
#include "envs/policy.h"
#include "envs/return_levels.h"
#include "io/json.h"
#include "options.h"

namespace laof::cli {
namespace {

struct Measure {
  int64_t frames = 0;
  double seconds = 0;
};

// Steps `env` with `policy` over episodes until at least `min_seconds` have passed.
Measure run(envs::Env& env, envs::Policy& policy, double min_seconds) {
  Measure m;
  const auto t0 = Clock::now();
  uint64_t seed = 1;
  while (m.seconds < min_seconds) {
    env.reset(seed);
    policy.begin_episode(seed);
    ++seed;
    while (!env.done()) {
      env.step(policy.act(env));
      ++m.frames;
    }
    m.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  }
  return m;
}

void print(const std::string& task, const char* policy, bool gt, int obs, int scale,
           const Measure& m) {
  io::print_line({{"figure", "env_fps"},
                  {"task", task},
                  {"policy", policy},
                  {"ground_truth", gt},
                  {"obs_size", obs},
                  {"render_scale", scale},
                  {"threads", 1},
                  {"frames", m.frames},
                  {"seconds", io::rounded(m.seconds, 3)},
                  {"frames_per_s", io::whole_number(static_cast<double>(m.frames) / m.seconds)}});
}

struct EnvBenchOptions {
  bool quick = false;
  int levels = 0;
  std::vector<std::string> tasks;
};

int bench_env(const EnvBenchOptions& opts) {
  const bool quick = opts.quick;
  const int levels = opts.levels;
  const std::vector<std::string>& tasks = opts.tasks;
  const double secs = quick ? 0.3 : 1.5;
  for (const std::string& task : tasks) {
    envs::Knobs k;
    auto env = envs::make_env(task, k);
    envs::RandomPolicy random(7);
    envs::ExpertPolicy expert(0.1, 7);
    env->set_ground_truth(false);
    print(task, "random", false, 64, 1, run(*env, random, secs));
    print(task, "expert", false, 64, 1, run(*env, expert, secs));
    env->set_ground_truth(true);
    print(task, "random", true, 64, 1, run(*env, random, secs));
    print(task, "expert", true, 64, 1, run(*env, expert, secs));
    k.render_scale = 4;
    auto big = envs::make_env(task, k);
    print(task, "expert", true, 64, 4, run(*big, expert, secs));
    // The generation pipeline into a temporary directory.
    const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                      ("laof_bench_env_" + std::to_string(::getpid()) + "_" + task);
    envs::GenerateOptions g;
    g.env = task;
    g.seed = 3;
    g.out_dir = dir.string();
    g.overwrite = true;
    g.level_episodes = 0;
    g.episodes = quick ? 4 : 16;
    const envs::GenerateSummary s = envs::generate_dataset(g);
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
    print(task, "pipeline", true, 64, 1, {s.frames, s.episode_seconds});
  }
  if (levels > 0)
    for (const std::string& task : tasks) {
      const auto t0 = Clock::now();
      const envs::ReturnLevels l = envs::measure_return_levels(task, {}, levels, 2024, 1);
      io::print_line(
          {{"figure", "return_levels"},
           {"task", task},
           {"episodes", l.episodes},
           {"seed", 2024},
           {"random", io::rounded(l.random, 4)},
           {"expert", io::rounded(l.expert, 4)},
           {"random_success", io::rounded(l.random_success, 4)},
           {"expert_success", io::rounded(l.expert_success, 4)},
           {"seconds", io::rounded(std::chrono::duration<double>(Clock::now() - t0).count(), 2)}});
    }
  return 0;
}

}  // namespace

void add_bench_env(CLI::App& bench, Command& run) {
  auto o = std::make_shared<EnvBenchOptions>();
  for (const auto& t : envs::all_tasks()) o->tasks.push_back(t.name);
  CLI::App& env = *bench.add_subcommand("env", "environment throughput (frames per second)");
  env.add_flag("--quick", o->quick, "a short run");
  env.add_option("--tasks", o->tasks, "comma-separated tasks (default: all)")
      ->delimiter(',')
      ->check(known_task());
  env.add_option(
         "--levels", o->levels,
         "also measure the random and expert return levels over N episodes per task (0: off)")
      ->type_name("N")
      ->check(at_least(1));
  env.callback([&run, o] { run = [o] { return bench_env(*o); }; });
}

}  // namespace laof::cli
