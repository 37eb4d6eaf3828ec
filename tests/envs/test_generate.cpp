// Recording episodes and generating datasets in the paper's layout.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "data/window_reader.h"
#include "env_test_util.h"
#include "envs/generate.h"
#include "envs/return_levels.h"

namespace laof::envs {
namespace {

namespace fs = std::filesystem;

struct TempDir : test::TempDir {
  TempDir() : test::TempDir("laof_gen_") {}
};

TEST(Record, TrajectoryFollowsTheDataContract) {
  Knobs k;
  k.max_steps = 40;
  auto env = make_env("fish", k);
  ExpertPolicy p(0.2, 1);
  const data::Trajectory t = record_episode(*env, p, 17);
  ASSERT_GE(t.T, 1);
  data::validate(t, "recorded");
  EXPECT_EQ(t.H, 64);
  EXPECT_EQ(t.ta.size(), static_cast<size_t>(t.T));
  for (int i = 0; i + 1 < t.T; ++i) EXPECT_EQ(t.done[static_cast<size_t>(i)], 0);
  EXPECT_EQ(t.done.back(), 1);
  float sum = 0;
  for (float r : t.rewards) sum += r;
  for (float e : t.ep_returns) EXPECT_EQ(e, sum);
  const size_t last = static_cast<size_t>(t.T - 1) * 64 * 64 * 2;
  for (size_t i = last; i < t.gt_flow.size(); ++i)
    ASSERT_EQ(t.gt_flow[i], 0.f) << "last flow is zero";
  // The frames are the environment's: replaying the actions reproduces obs[t].
  env->reset(17);
  for (int i = 0; i < t.T; ++i) {
    ASSERT_TRUE(std::equal(env->obs().begin(), env->obs().end(),
                           t.obs.begin() + static_cast<long>(i) * 64 * 64 * 3));
    if (i + 1 < t.T) env->step(static_cast<int>(t.ta[static_cast<size_t>(i)]));
  }
  EXPECT_EQ(t.attributes.at("episode_seed"), "17");
}

TEST(Generate, DatasetIsDeterministicWhateverTheThreads) {
  TempDir tmp;
  GenerateOptions o;
  o.env = "fish";
  o.knobs.max_steps = 50;
  o.episodes = 5;
  o.seed = 3;
  o.test_fraction = 0.2;
  o.episodes_per_file = 2;
  o.level_episodes = 4;
  o.out_dir = tmp.file("a");
  const GenerateSummary s1 = generate_dataset(o);
  o.out_dir = tmp.file("b");
  o.threads = 2;
  const GenerateSummary s2 = generate_dataset(o);
  EXPECT_EQ(s1.frames, s2.frames);
  EXPECT_EQ(s1.train_episodes, 4);
  EXPECT_EQ(s1.test_episodes, 1);
  EXPECT_EQ(s1.files, 3);  // train 2 + 2, test 1
  const data::Dataset a = data::Dataset::open(tmp.file("a")),
                      b = data::Dataset::open(tmp.file("b"));
  EXPECT_FALSE(a.manifest().scanned);
  EXPECT_EQ(a.manifest().env, "fish");
  EXPECT_TRUE(a.manifest().has_return_levels);
  EXPECT_EQ(a.trajectories("train").size(), 4u);
  EXPECT_EQ(a.trajectories("test").size(), 1u);
  const auto ta = a.trajectories(), tb = b.trajectories();
  ASSERT_EQ(ta.size(), tb.size());
  for (size_t i = 0; i < ta.size(); ++i) {
    const data::Trajectory x = a.read(ta[i]), y = b.read(tb[i]);
    EXPECT_EQ(x.obs, y.obs);
    EXPECT_EQ(x.ta, y.ta);
    EXPECT_EQ(x.gt_flow, y.gt_flow);
    EXPECT_EQ(x.gt_mask, y.gt_mask);
    EXPECT_EQ(x.rewards, y.rewards);
    EXPECT_EQ(ta[i].episode, tb[i].episode);
  }
  const data::TrajectoryFileReader f(a.path_of(ta[0]));
  const data::Attributes attrs = f.attributes();
  EXPECT_EQ(attrs.at("env"), "fish");
  EXPECT_EQ(attrs.at("seed"), "3");
  EXPECT_EQ(attrs.at("version"), "1");
  EXPECT_NE(attrs.at("knobs").find("\"max_steps\":50"), std::string::npos);
  // Windows for training come straight out of it.
  data::WindowOptions wo;
  wo.flow_field = "";
  data::WindowReader r(a, wo);
  const data::WindowBatch batch = r.batch(0, 0, 8);
  EXPECT_EQ(batch.n, 8);
  // An existing dataset is not overwritten by accident.
  o.threads = 1;
  EXPECT_THROW(generate_dataset(o), std::runtime_error);
  o.overwrite = true;
  EXPECT_NO_THROW(generate_dataset(o));
}

TEST(Generate, ReachWithRenderFramesAndInstructions) {
  TempDir tmp;
  GenerateOptions o;
  o.env = "reach";
  o.knobs.max_steps = 30;
  o.knobs.render_scale = 2;
  o.store_render = true;
  o.episodes = 2;
  o.seed = 8;
  o.test_fraction = 0;
  o.level_episodes = 0;
  o.out_dir = tmp.file("r");
  generate_dataset(o);
  const data::Dataset d = data::Dataset::open(o.out_dir);
  ASSERT_EQ(d.trajectories("train").size(), 2u);
  const data::Trajectory t = d.read(d.trajectories()[0]);
  EXPECT_EQ(t.action_dim, 3);
  EXPECT_TRUE(t.ta.empty());
  EXPECT_EQ(t.actions.size(), static_cast<size_t>(t.T) * 3);
  EXPECT_FALSE(t.instruction.empty());
  EXPECT_EQ(t.render_size, 128);
  EXPECT_EQ(t.obs_render.size(), static_cast<size_t>(t.T) * 128 * 128 * 3);
  for (float a : t.actions) {
    EXPECT_GE(a, -1.f);
    EXPECT_LE(a, 1.f);
  }
}

TEST(Generate, RejectsBadOptions) {
  TempDir tmp;
  GenerateOptions o;
  o.out_dir = tmp.file("x");
  o.episodes = 0;
  EXPECT_THROW(generate_dataset(o), std::invalid_argument);
  o.episodes = 2;
  o.env = "pong";
  EXPECT_THROW(generate_dataset(o), std::invalid_argument);
  o.env = "fish";
  o.test_fraction = 1.0;
  EXPECT_THROW(generate_dataset(o), std::invalid_argument);
  o.test_fraction = 0.1;
  o.store_render = true;
  EXPECT_THROW(generate_dataset(o), std::invalid_argument);
}

// A throw on a worker thread reaches the caller as the exception (it used to be
// std::terminate: the threads were bare std::threads).
TEST(Generate, AnErrorOnAWorkerThreadIsThrownToTheCaller) {
  TempDir tmp;
  GenerateOptions o;
  o.env = "fish";
  o.knobs.max_steps = 20;
  o.episodes = 4;
  o.threads = 2;
  o.level_episodes = 0;
  o.out_dir = tmp.file("x");
  o.recorded = [](int64_t episode, data::Trajectory&) -> bool {
    if (episode == 1) throw std::runtime_error("episode 1 unreadable");
    return false;  // record it here
  };
  try {
    generate_dataset(o);
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "episode 1 unreadable");
  }
  EXPECT_THROW(measure_return_levels("pong", Knobs{}, 4, 1, 2), std::invalid_argument);
}

}  // namespace
}  // namespace laof::envs

namespace laof::envs {
namespace {

TEST(Generate, MinReturnKeepsOnlyGoodEpisodesDeterministically) {
  TempDir tmp;
  GenerateOptions o;
  o.env = "leap";
  o.episodes = 4;
  o.seed = 21;
  o.epsilon = 0.3;
  o.test_fraction = 0;
  o.level_episodes = 0;
  o.min_return = 10;  // crossed the road and the river
  o.out_dir = tmp.file("a");
  const GenerateSummary a = generate_dataset(o);
  o.threads = 3;
  o.out_dir = tmp.file("b");
  const GenerateSummary b = generate_dataset(o);
  EXPECT_EQ(a.episodes, 4);
  EXPECT_GT(a.played, 4);
  EXPECT_EQ(a.played, b.played);
  const data::Dataset da = data::Dataset::open(tmp.file("a")),
                      db = data::Dataset::open(tmp.file("b"));
  const auto ta = da.trajectories(), tb = db.trajectories();
  ASSERT_EQ(ta.size(), 4u);
  for (size_t i = 0; i < ta.size(); ++i) {
    EXPECT_GE(ta[i].ret, 10);
    EXPECT_EQ(ta[i].episode, tb[i].episode);
    EXPECT_EQ(da.read(ta[i]).obs, db.read(tb[i]).obs);
  }
  o.min_return = 1000;  // impossible
  o.max_attempts_factor = 2;
  o.out_dir = tmp.file("c");
  EXPECT_THROW(generate_dataset(o), std::runtime_error);
}

}  // namespace
}  // namespace laof::envs

namespace laof::envs {
namespace {

TEST(Replay, ReproducesARecordedEpisodeAtAnotherRenderScale) {
  for (const char* task : {"leap", "reach"}) {
    Knobs k;
    k.max_steps = 40;
    auto env = make_env(task, k);
    ExpertPolicy p(0.2, 2);
    const data::Trajectory rec = record_episode(*env, p, 31);
    const data::Trajectory same = replay_episode(*env, rec);
    EXPECT_EQ(same.obs, rec.obs) << task;
    EXPECT_EQ(same.gt_flow, rec.gt_flow) << task;
    k.render_scale = 4;
    auto big = make_env(task, k);
    const data::Trajectory hi = replay_episode(*big, rec, true);
    EXPECT_EQ(hi.T, rec.T);
    EXPECT_EQ(hi.render_size, 256);
    EXPECT_EQ(hi.rewards, rec.rewards) << "same game";
    data::Trajectory broken = rec;
    broken.attributes.erase("episode_seed");
    EXPECT_THROW(replay_episode(*env, broken), std::runtime_error);
  }
  EXPECT_EQ(knobs_to_map(knobs_from_map(knobs_to_map(resolve_knobs("fish", {})))),
            knobs_to_map(resolve_knobs("fish", {})));
}

}  // namespace
}  // namespace laof::envs
