#pragma once
// Policies and rollouts: the one interface through which anything (random, scripted expert,
// a learned network) acts in an environment.
//
//   envs::FunctionPolicy net([&](const envs::Env& e) { return my_net(e.obs(), e.instruction()); });
//   envs::EpisodeStats s = envs::rollout(*env, net, seed);
//
// Normalised return (discrete tasks, as the paper): (R - random) / (expert - random), with the
// random and expert levels of ReturnLevels (return_levels.h has the measured defaults).
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "envs/env.h"
#include "nn/rng.h"

namespace laof::envs {

class Policy {
 public:
  virtual ~Policy() = default;
  // Called by rollout() before the first step of an episode.
  virtual void begin_episode(uint64_t episode_seed) { (void)episode_seed; }
  // The action in the environment's current state (obs(), instruction(); experts may look at
  // the true state through Env::expert_action()).
  virtual Action act(const Env& env) = 0;
};

// Uniform random actions: a discrete index in 0..8, or values uniform in [-1, 1].
// Stream: CounterRng(seed, {episode_seed, "RANDOM"}).
class RandomPolicy final : public Policy {
 public:
  explicit RandomPolicy(uint64_t seed = 0) : seed_(seed) {}
  void begin_episode(uint64_t episode_seed) override;
  Action act(const Env& env) override;

 private:
  uint64_t seed_;
  nn::CounterRng rng_{0};
};

// Sticky random actions, a more diverse behaviour than the expert's (issue 19: the fish
// expert takes one action in ~86 % of its windows): at each step that is not already holding
// one, with probability p the behaviour switches to a uniformly random action (as
// RandomPolicy) that is then taken for L steps, this one included, L geometric on {1, 2, ...}
// with mean `mean` (P(L = k) = (1 - q)^(k-1) q, q = 1 / mean); then the expert resumes.
// p = 0: off (the expert's behaviour and stream exactly as without it).
struct StickyRandom {
  double p = 0;
  double mean = 8;
};

// The scripted expert with epsilon-random actions: with probability epsilon per step a
// random action (as RandomPolicy), else Env::expert_action(); with sticky random actions on,
// a held sticky action replaces both. Deterministic per (seed, episode_seed). Streams:
// CounterRng(seed, {episode_seed, "EXPERT"}) (one coin and one random action per step, also
// while a sticky action is held) and, for the sticky actions only,
// CounterRng(seed, {episode_seed, "STICKY"}). Throws std::invalid_argument for p outside
// [0, 1] or mean < 1.
class ExpertPolicy final : public Policy {
 public:
  explicit ExpertPolicy(double epsilon = 0, uint64_t seed = 0, StickyRandom sticky = {});
  void begin_episode(uint64_t episode_seed) override;
  Action act(const Env& env) override;
  double epsilon() const { return epsilon_; }
  const StickyRandom& sticky() const { return sticky_; }

 private:
  double epsilon_;
  uint64_t seed_;
  StickyRandom sticky_;
  nn::CounterRng rng_{0}, sticky_rng_{0};
  Action held_;
  int64_t hold_ = 0;  // steps the held sticky action still has
};

// Any callable (e.g. a learned network over env.obs()).
class FunctionPolicy final : public Policy {
 public:
  explicit FunctionPolicy(std::function<Action(const Env&)> f) : f_(std::move(f)) {}
  Action act(const Env& env) override { return f_(env); }

 private:
  std::function<Action(const Env&)> f_;
};

struct EpisodeStats {
  double ret = 0;        // sum of rewards
  int length = 0;        // steps
  bool success = false;  // win / instruction fulfilled
  bool truncated = false;
};

// Resets env with `episode_seed`, then steps with `policy` until the episode is over.
EpisodeStats rollout(Env& env, Policy& policy, uint64_t episode_seed);

struct EvalStats {
  int episodes = 0;
  double mean_return = 0, std_return = 0, success_rate = 0, mean_length = 0;
};
// rollout() on seeds first_seed, first_seed + 1, ... (episodes of them).
EvalStats evaluate(Env& env, Policy& policy, uint64_t first_seed, int episodes);

}  // namespace laof::envs
