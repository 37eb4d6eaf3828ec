#include "envs/return_levels.h"

#include <stdexcept>
#include <vector>

#include "envs/env.h"
#include "envs/policy.h"
#include "nn/parallel.h"
#include "nn/rng.h"

namespace laof::envs {
namespace {
constexpr uint64_t kLevelsTag = 0x4c4556454c53ull;  // "LEVELS"
}

ReturnLevels measure_return_levels(const std::string& task, const Knobs& knobs, int episodes,
                                   uint64_t seed, int threads) {
  if (episodes < 1) throw std::invalid_argument("measure_return_levels: episodes must be >= 1");
  threads = std::max(1, std::min(threads, episodes));
  std::vector<double> rnd(static_cast<size_t>(episodes)), exp(static_cast<size_t>(episodes));
  std::vector<double> rs(static_cast<size_t>(episodes)), es(static_cast<size_t>(episodes));
  auto work = [&](int first) {
    auto env = make_env(task, knobs);
    env->set_ground_truth(false);
    RandomPolicy random(seed);
    ExpertPolicy expert(0.0, seed);
    for (int i = first; i < episodes; i += threads) {
      const uint64_t s = nn::hash_u64(seed, static_cast<uint64_t>(i), kLevelsTag);
      const EpisodeStats a = rollout(*env, random, s);
      const EpisodeStats b = rollout(*env, expert, s);
      rnd[static_cast<size_t>(i)] = a.ret;
      rs[static_cast<size_t>(i)] = a.success;
      exp[static_cast<size_t>(i)] = b.ret;
      es[static_cast<size_t>(i)] = b.success;
    }
  };
  nn::parallel_for(threads, threads, work);  // item t: episodes t, t + threads, ...
  ReturnLevels l;
  l.episodes = episodes;
  for (int i = 0; i < episodes; ++i) {  // summed in episode order: thread-independent
    l.random += rnd[static_cast<size_t>(i)];
    l.expert += exp[static_cast<size_t>(i)];
    l.random_success += rs[static_cast<size_t>(i)];
    l.expert_success += es[static_cast<size_t>(i)];
  }
  l.random /= episodes;
  l.expert /= episodes;
  l.random_success /= episodes;
  l.expert_success /= episodes;
  return l;
}

ReturnLevels reference_return_levels(const std::string& task) {
  // Measured with measure_return_levels(task, {}, 400, 2024) (`laof bench env --levels 400`
  // prints the same figures) at each task's default knobs.
  ReturnLevels l;
  l.episodes = 400;
  if (task == "fish") {
    l.random = 0.7575, l.expert = 21.4550, l.random_success = 0, l.expert_success = 0.6575;
  } else if (task == "chase") {
    l.random = 1.6775, l.expert = 22.8350, l.random_success = 0, l.expert_success = 0.05;
  } else if (task == "leap") {
    l.random = 0, l.expert = 9.875, l.random_success = 0, l.expert_success = 0.9875;
  } else if (task == "heist") {
    l.random = 0, l.expert = 9.975, l.random_success = 0, l.expert_success = 0.9975;
  } else if (task == "reach") {
    l.random = 0.04, l.expert = 0.81, l.random_success = 0.04, l.expert_success = 0.81;
  } else {
    throw std::invalid_argument("reference_return_levels: unknown task '" + task + "'");
  }
  return l;
}

double normalised_return(double R, const ReturnLevels& levels) {
  if (!(levels.expert > levels.random))
    throw std::invalid_argument("normalised_return: expert level must exceed the random level");
  return (R - levels.random) / (levels.expert - levels.random);
}

}  // namespace laof::envs
