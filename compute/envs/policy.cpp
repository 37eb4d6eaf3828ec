#include "envs/policy.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace laof::envs {
namespace {

constexpr uint64_t kRandomTag = 0x52414e444f4dull;  // "RANDOM"
constexpr uint64_t kExpertTag = 0x455850455254ull;  // "EXPERT"
constexpr uint64_t kStickyTag = 0x535449434b59ull;  // "STICKY"

Action random_action(const Env& env, nn::CounterRng& rng) {
  const ActionSpace sp = env.action_space();
  if (sp.discrete)
    return Action::discrete(static_cast<int>(rng.uniform_index(static_cast<uint64_t>(sp.n))));
  std::vector<float> v(static_cast<size_t>(sp.n));
  for (float& x : v) x = 2 * rng.uniform() - 1;
  return Action::continuous(std::move(v));
}

}  // namespace

void RandomPolicy::begin_episode(uint64_t episode_seed) {
  rng_ = nn::CounterRng(seed_, {episode_seed, kRandomTag});
}

Action RandomPolicy::act(const Env& env) {
  return random_action(env, rng_);
}

ExpertPolicy::ExpertPolicy(double epsilon, uint64_t seed, StickyRandom sticky)
    : epsilon_(epsilon), seed_(seed), sticky_(sticky) {
  if (!(sticky_.p >= 0 && sticky_.p <= 1))
    throw std::invalid_argument("sticky random actions: p must be in [0, 1], got " +
                                std::to_string(sticky_.p));
  if (!(sticky_.mean >= 1 && sticky_.mean <= 1e6))
    throw std::invalid_argument("sticky random actions: the mean hold must be in [1, 1e6], got " +
                                std::to_string(sticky_.mean));
}

void ExpertPolicy::begin_episode(uint64_t episode_seed) {
  rng_ = nn::CounterRng(seed_, {episode_seed, kExpertTag});
  sticky_rng_ = nn::CounterRng(seed_, {episode_seed, kStickyTag});
  hold_ = 0;
}

Action ExpertPolicy::act(const Env& env) {
  // Always draw the coin and the random action, so the stream position depends only on t.
  const bool explore = rng_.uniform() < epsilon_;
  Action r = random_action(env, rng_);
  if (sticky_.p > 0) {
    if (hold_ == 0 && sticky_rng_.uniform() < sticky_.p) {
      held_ = random_action(env, sticky_rng_);
      // Geometric by inversion: L = 1 + floor(ln(1 - u) / ln(1 - q)), u in [0, 1).
      hold_ = 1;
      if (sticky_.mean > 1) {
        const double u = sticky_rng_.uniform();
        const double extra = std::floor(std::log1p(-u) / std::log1p(-1.0 / sticky_.mean));
        hold_ += static_cast<int64_t>(std::min(extra, 1e6));
      }
    }
    if (hold_ > 0) {
      --hold_;
      return held_;
    }
  }
  if (explore) return r;
  return env.expert_action();
}

EpisodeStats rollout(Env& env, Policy& policy, uint64_t episode_seed) {
  env.reset(episode_seed);
  policy.begin_episode(episode_seed);
  EpisodeStats s;
  while (!env.done()) {
    const StepResult r = env.step(policy.act(env));
    s.ret += r.reward;
    s.truncated = r.truncated;
  }
  s.length = env.t();
  s.success = env.success();
  return s;
}

EvalStats evaluate(Env& env, Policy& policy, uint64_t first_seed, int episodes) {
  EvalStats e;
  double sum = 0, sum2 = 0, succ = 0, len = 0;
  for (int i = 0; i < episodes; ++i) {
    const EpisodeStats s = rollout(env, policy, first_seed + static_cast<uint64_t>(i));
    sum += s.ret;
    sum2 += s.ret * s.ret;
    succ += s.success;
    len += s.length;
  }
  e.episodes = episodes;
  if (episodes > 0) {
    e.mean_return = sum / episodes;
    e.std_return = std::sqrt(std::max(0.0, sum2 / episodes - e.mean_return * e.mean_return));
    e.success_rate = succ / episodes;
    e.mean_length = len / episodes;
  }
  return e;
}

}  // namespace laof::envs
