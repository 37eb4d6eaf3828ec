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
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "envs/env.h"
#include "envs/generate.h"
#include "envs/policy.h"
#include "envs/return_levels.h"
#include "io/json.h"

namespace laof::cli {
namespace {

using Clock = std::chrono::steady_clock;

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

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string x; std::getline(ss, x, ',');)
    if (!x.empty()) out.push_back(x);
  return out;
}

}  // namespace

int bench_env(const Args& args) {
  bool quick = false;
  int levels = 0;
  std::vector<std::string> tasks;
  for (const auto& t : envs::all_tasks()) tasks.push_back(t.name);
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--quick") {
      quick = true;
    } else if (args[i] == "--tasks" && i + 1 < args.size()) {
      tasks = split_list(args[++i]);
      for (const auto& t : tasks) envs::task_info(t);
    } else if (args[i] == "--levels" && i + 1 < args.size()) {
      levels = std::stoi(args[++i]);
      if (levels < 1) throw std::invalid_argument("--levels must be >= 1");
    } else {
      throw std::invalid_argument(
          "usage: laof bench env [--quick] [--tasks fish,chase,...] [--levels N]");
    }
  }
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

}  // namespace laof::cli
