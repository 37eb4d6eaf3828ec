// Determinism, the step interface, knobs.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "envs/env.h"
#include "envs/policy.h"

namespace laof::envs {
namespace {

struct Trace {
  std::vector<uint8_t> obs, mask;
  std::vector<float> flow, rewards;
  std::vector<int> done;
};

Trace play(const std::string& task, const Knobs& k, uint64_t seed, int steps, double eps) {
  auto env = make_env(task, k);
  ExpertPolicy p(eps, 5);
  env->reset(seed);
  p.begin_episode(seed);
  Trace t;
  for (int i = 0; i < steps && !env->done(); ++i) {
    const StepResult r = env->step(p.act(*env));
    t.obs.insert(t.obs.end(), env->obs().begin(), env->obs().end());
    t.mask.insert(t.mask.end(), env->mask().begin(), env->mask().end());
    t.flow.insert(t.flow.end(), env->flow().begin(), env->flow().end());
    t.rewards.push_back(r.reward);
    t.done.push_back(r.done);
  }
  return t;
}

class EveryTask : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryTask, SameSeedSameEpisodeBitForBit) {
  Knobs k;
  k.camera_shake = 1;
  k.bg_motion = 0.5;
  k.color_jitter = 0.5;
  const Trace a = play(GetParam(), k, 42, 120, 0.3);
  const Trace b = play(GetParam(), k, 42, 120, 0.3);
  EXPECT_EQ(a.obs, b.obs);
  EXPECT_EQ(a.mask, b.mask);
  EXPECT_EQ(a.flow, b.flow);
  EXPECT_EQ(a.rewards, b.rewards);
  EXPECT_EQ(a.done, b.done);
  const Trace c = play(GetParam(), k, 43, 120, 0.3);
  EXPECT_NE(a.obs, c.obs);
}

TEST_P(EveryTask, ResetReplaysTheEpisode) {
  auto env = make_env(GetParam());
  RandomPolicy p(3);
  std::vector<uint8_t> first;
  for (int rep = 0; rep < 2; ++rep) {
    env->reset(9);
    p.begin_episode(9);
    std::vector<uint8_t> seen(env->obs().begin(), env->obs().end());
    for (int i = 0; i < 30 && !env->done(); ++i) {
      env->step(p.act(*env));
      seen.insert(seen.end(), env->obs().begin(), env->obs().end());
    }
    if (rep == 0)
      first = seen;
    else
      EXPECT_EQ(first, seen);
  }
}

TEST_P(EveryTask, VisualKnobsDoNotChangeTheGame) {
  // Shake, background motion, jitter and lighting use their own random stream.
  Knobs plain, visual;
  visual.camera_shake = 2;
  visual.bg_motion = 1;
  visual.color_jitter = 1;
  visual.lighting = 1;
  visual.texture_change = 0.2;
  const Trace a = play(GetParam(), plain, 7, 150, 0.0);
  const Trace b = play(GetParam(), visual, 7, 150, 0.0);
  EXPECT_EQ(a.rewards, b.rewards);
  EXPECT_EQ(a.done, b.done);
  EXPECT_NE(a.obs, b.obs);
}

TEST_P(EveryTask, ShapesAndFirstFlowIsZero) {
  Knobs k;
  k.obs_size = 48;
  k.render_scale = 2;
  auto env = make_env(GetParam(), k);
  env->reset(1);
  EXPECT_EQ(env->obs().size(), 48u * 48 * 3);
  EXPECT_EQ(env->mask().size(), 48u * 48);
  EXPECT_EQ(env->flow().size(), 48u * 48 * 2);
  EXPECT_EQ(env->render_obs().size(), 96u * 96 * 3);
  for (float f : env->flow()) ASSERT_EQ(f, 0.f);
  size_t agent = 0;
  for (uint8_t m : env->mask()) agent += m;
  EXPECT_GT(agent, 4u) << "the agent is visible after reset";
  env->set_ground_truth(false);
  env->reset(1);
  EXPECT_TRUE(env->mask().empty());
  EXPECT_TRUE(env->flow().empty());
  EXPECT_EQ(env->obs().size(), 48u * 48 * 3);
}

TEST_P(EveryTask, StepErrors) {
  auto env = make_env(GetParam());
  EXPECT_THROW(env->step(0), std::logic_error);  // before reset
  env->reset(1);
  if (env->action_space().discrete) {
    EXPECT_THROW(env->step(9), std::invalid_argument);
    EXPECT_THROW(env->step(-1), std::invalid_argument);
    EXPECT_THROW(env->step(std::vector<float>{0.f}), std::invalid_argument);
  } else {
    const int n = env->action_space().n;
    EXPECT_THROW(env->step(std::vector<float>(static_cast<size_t>(n + 1), 0.f)),
                 std::invalid_argument);
    std::vector<float> nan(static_cast<size_t>(n), 0.f);
    nan[0] = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(env->step(nan), std::invalid_argument);
    const StepResult r = env->step(std::vector<float>(static_cast<size_t>(n), 5.f));
    for (float v : r.action.values) EXPECT_EQ(v, 1.f) << "clipped to [-1, 1]";
  }
  RandomPolicy p(1);
  p.begin_episode(1);
  while (!env->done()) env->step(p.act(*env));
  EXPECT_LE(env->t(), env->knobs().max_steps);
  EXPECT_THROW(env->step(p.act(*env)), std::logic_error);  // after the end
}

INSTANTIATE_TEST_SUITE_P(Tasks, EveryTask,
                         ::testing::Values("fish", "chase", "leap", "heist", "reach"),
                         [](const auto& p) { return p.param; });

TEST(Knobs, ParseResolveAndErrors) {
  Knobs k;
  set_knob(k, "distractors", "5");
  set_knob(k, "camera_shake", "1.5");
  EXPECT_EQ(k.distractors, 5);
  EXPECT_DOUBLE_EQ(k.camera_shake, 1.5);
  EXPECT_THROW(set_knob(k, "nope", "1"), std::invalid_argument);
  EXPECT_THROW(set_knob(k, "obs_size", "64px"), std::invalid_argument);
  EXPECT_THROW(set_knob(k, "obs_size", "6.5"), std::invalid_argument);
  const Knobs r = resolve_knobs("fish", Knobs{});
  EXPECT_EQ(r.distractors, 8);
  EXPECT_EQ(r.camera_shake, 0);
  Knobs bad;
  bad.render_scale = 9;
  EXPECT_THROW(resolve_knobs("fish", bad), std::invalid_argument);
  EXPECT_THROW(make_env("pong"), std::invalid_argument);
  // knobs_to_map reads back exactly.
  Knobs back;
  for (const auto& [name, v] : knobs_to_map(r)) set_knob(back, name, v);
  EXPECT_EQ(knobs_to_map(back), knobs_to_map(r));
}

TEST(Knobs, AgentPromptsAreDocumented) {
  EXPECT_EQ(task_info("fish").agent_prompt, "green");
  EXPECT_EQ(task_info("chase").agent_prompt, "purple");
  EXPECT_EQ(task_info("leap").agent_prompt, "orange-white");
  EXPECT_EQ(task_info("heist").agent_prompt, "green");
  EXPECT_EQ(task_info("reach").agent_prompt, "yellow");
}

TEST(Reach, InstructionNamesAnObjectAndContinuousActions) {
  auto env = make_env("reach");
  int push = 0;
  for (uint64_t s = 0; s < 20; ++s) {
    env->reset(s);
    const std::string ins = env->instruction();
    EXPECT_TRUE(ins.rfind("reach the ", 0) == 0 || ins.rfind("push the ", 0) == 0) << ins;
    push += ins.rfind("push", 0) == 0;
  }
  EXPECT_GT(push, 2);
  EXPECT_LT(push, 18);
  EXPECT_FALSE(env->action_space().discrete);
  EXPECT_EQ(env->action_space().n, 3);
}

}  // namespace
}  // namespace laof::envs
