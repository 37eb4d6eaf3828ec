// The scripted experts beat random play by a wide margin; rollouts and normalised returns.
#include <gtest/gtest.h>

#include <ostream>
#include <string>

#include "envs/env.h"
#include "envs/policy.h"
#include "envs/return_levels.h"

namespace laof::envs {
namespace {

struct Margin {
  std::string task;
  double min_return_gap;   // expert mean return - random mean return >=
  double min_success_gap;  // expert success rate - random success rate >=
};

void PrintTo(const Margin& m, std::ostream* os) {
  *os << m.task;
}

class ExpertBeatsRandom : public ::testing::TestWithParam<Margin> {};

// Margins (20 episodes each, default knobs, seeds 1000..1019): fish +10 return (eats ~20 vs
// ~1), chase +15 (orbs), leap +6 (10 for crossing: success +0.6), heist +5 (10 for the gem:
// success +0.5), reach: success +0.5 (reward 1 on success).
TEST_P(ExpertBeatsRandom, ByAWideMargin) {
  const Margin& m = GetParam();
  auto env = make_env(m.task);
  env->set_ground_truth(false);
  RandomPolicy random(1);
  ExpertPolicy expert(0.0, 1);
  const EvalStats r = evaluate(*env, random, 1000, 20);
  const EvalStats e = evaluate(*env, expert, 1000, 20);
  EXPECT_GE(e.mean_return - r.mean_return, m.min_return_gap)
      << m.task << ": expert " << e.mean_return << " random " << r.mean_return;
  EXPECT_GE(e.success_rate - r.success_rate, m.min_success_gap)
      << m.task << ": expert success " << e.success_rate << " random " << r.success_rate;
  RecordProperty("random_return", std::to_string(r.mean_return));
  RecordProperty("expert_return", std::to_string(e.mean_return));
}

INSTANTIATE_TEST_SUITE_P(Tasks, ExpertBeatsRandom,
                         ::testing::Values(Margin{"fish", 10, 0.3}, Margin{"chase", 15, 0},
                                           Margin{"leap", 6, 0.6}, Margin{"heist", 5, 0.5},
                                           Margin{"reach", 0.5, 0.5}),
                         [](const auto& p) { return p.param.task; });

TEST(ReturnLevels, ReferenceTableAgreesWithAFreshMeasurement) {
  for (const TaskInfo& t : all_tasks()) {
    const ReturnLevels ref = reference_return_levels(t.name);
    EXPECT_GT(ref.expert, ref.random) << t.name;
    // 24 episodes on other seeds: within a loose band of the 400-episode reference.
    const ReturnLevels now = measure_return_levels(t.name, {}, 24, 77, 2);
    const double span = ref.expert - ref.random;
    EXPECT_NEAR(now.random, ref.random, 0.3 * span + 0.1) << t.name;
    EXPECT_NEAR(now.expert, ref.expert, 0.3 * span + 0.1) << t.name;
    EXPECT_NEAR(normalised_return(ref.expert, ref), 1.0, 1e-12);
    EXPECT_NEAR(normalised_return(ref.random, ref), 0.0, 1e-12);
  }
  EXPECT_THROW(reference_return_levels("pong"), std::invalid_argument);
}

TEST(ReturnLevels, ThreadsDoNotChangeTheResult) {
  const ReturnLevels a = measure_return_levels("leap", {}, 6, 5, 1);
  const ReturnLevels b = measure_return_levels("leap", {}, 6, 5, 3);
  EXPECT_EQ(a.random, b.random);
  EXPECT_EQ(a.expert, b.expert);
}

TEST(Rollout, AnyPolicyThroughOneInterface) {
  auto env = make_env("reach");
  int calls = 0;
  FunctionPolicy still([&](const Env& e) {
    ++calls;
    EXPECT_FALSE(e.instruction().empty());
    EXPECT_EQ(e.obs().size(), 64u * 64 * 3);
    return Action::continuous(std::vector<float>(3, 0.f));
  });
  const EpisodeStats s = rollout(*env, still, 3);
  EXPECT_EQ(calls, s.length);
  EXPECT_EQ(s.length, env->knobs().max_steps);  // never moves: never succeeds
  EXPECT_TRUE(s.truncated);
  auto fish = make_env("fish");
  FunctionPolicy noop([](const Env&) { return Action::discrete(0); });
  const EvalStats e = evaluate(*fish, noop, 0, 3);
  EXPECT_EQ(e.episodes, 3);
  EXPECT_GT(e.mean_length, 0);
}

TEST(Rollout, EpsilonExpertIsDeterministicAndVaried) {
  auto env = make_env("chase");
  env->set_ground_truth(false);
  std::vector<int> a, b;
  for (auto* out : {&a, &b}) {
    ExpertPolicy p(0.25, 9);
    env->reset(5);
    p.begin_episode(5);
    while (!env->done() && out->size() < 200) {
      const Action act = p.act(*env);
      out->push_back(act.index);
      env->step(act);
    }
  }
  EXPECT_EQ(a, b);
  std::vector<int> hist(9, 0);
  for (int x : a) hist[static_cast<size_t>(x)]++;
  for (int i = 0; i < 9; ++i)
    EXPECT_GT(hist[static_cast<size_t>(i)], 0) << "action " << i << " never taken";
}

}  // namespace
}  // namespace laof::envs
