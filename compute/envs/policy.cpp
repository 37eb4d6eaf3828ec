#include "envs/policy.h"

#include <cmath>

namespace laof::envs {
namespace {

constexpr uint64_t kRandomTag = 0x52414e444f4dull;  // "RANDOM"
constexpr uint64_t kExpertTag = 0x455850455254ull;  // "EXPERT"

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

void ExpertPolicy::begin_episode(uint64_t episode_seed) {
  rng_ = nn::CounterRng(seed_, {episode_seed, kExpertTag});
}

Action ExpertPolicy::act(const Env& env) {
  // Always draw the coin and the random action, so the stream position depends only on t.
  const bool explore = rng_.uniform() < epsilon_;
  Action r = random_action(env, rng_);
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
