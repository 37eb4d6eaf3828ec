// `reach`: continuous actions, instructions, the instruction embedding of the latent policy, a
// whole job with a Gaussian latent.
#include <gtest/gtest.h>

#include <filesystem>

#include "envs/generate.h"
#include "jobs/dataset_batches.h"
#include "jobs/latent_policy.h"
#include "jobs/run.h"
#include "jobs_test_util.h"

namespace laof::jobs {
namespace {

struct TinyReach {
  TinyReach() : dir(test::temp_dir("reach16")) {
    envs::GenerateOptions g;
    g.env = "reach";
    g.knobs.obs_size = 16;
    g.knobs.max_steps = 30;
    g.episodes = 12;
    g.seed = 5;
    g.out_dir = dir;
    g.test_fraction = 0.25;
    g.level_episodes = 0;
    envs::generate_dataset(g);
  }
  ~TinyReach() { std::filesystem::remove_all(dir); }
  std::string dir;
};

std::string reach_job(const std::string& dir) {
  return "name: \"r\" training { data { dataset_dir: \"" + dir +
         "\" } model { method: \"lapo\" latent: \"gaussian\" image_size: 16 "
         "impala_channels: [4, 8, 8] impala_features: 32 unet_base: 4 } steps: 4 batch_size: 8 "
         "micro_shards: 2 action_ratio: 0.2 probe { steps: 50 samples: 64 } "
         "distill { steps: 3 } decoder { steps: 10 episodes: 2 max_episode_steps: 5 } }";
}

TEST(Reach, InstructionsReachTheLatentPolicy) {
  TinyReach r;
  const TrainingSetup s = training_setup(parse_spec(reach_job(r.dir)));
  BatchData data(s);
  ASSERT_FALSE(data.discrete());
  ASSERT_GE(data.instructions().size(), 2u);
  for (const std::string& i : data.instructions())
    EXPECT_TRUE(i.rfind("reach the ", 0) == 0 || i.rfind("push the ", 0) == 0) << i;
  const methods::Batch b = data.draw(Pool::kAll, 0, 0, 8);
  ASSERT_EQ(b.instruction.size(), 8u);
  ASSERT_TRUE(b.actions_cont.defined());
  for (int id : b.instruction) EXPECT_GE(id, 0);
  // The policy's output depends on the instruction: same frame, two instructions.
  const TrainingSetup rs = data.resolved(s);
  LatentPolicy pi(rs.model, static_cast<int>(data.instructions().size()));
  const std::vector<float> p = pi.store.init_params(3);
  nn::Graph g(pi.store, p.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
  nn::Tensor two = nn::Tensor::empty({2, 3, 16, 16});
  for (int64_t i = 0; i < two.size(); ++i)
    two[i] = b.obs_t[i % (3 * 256)];  // the first frame, twice
  const nn::Tensor z = g.value(pi(g, g.constant(two), {0, 1}));
  double diff = 0;
  for (int j = 0; j < z.dim(1); ++j) diff += std::abs(z[j] - z[z.dim(1) + j]);
  EXPECT_GT(diff, 0.0);
  EXPECT_THROW(pi(g, g.constant(two), {0}), std::invalid_argument);
}

TEST(Reach, WholeJobWithAGaussianLatentIsDeterministic) {
  TinyReach r;
  const proto::JobSpec spec = parse_spec(reach_job(r.dir));
  RunOptions a, b;
  a.out_dir = test::temp_dir("reach_a");
  b.out_dir = test::temp_dir("reach_b");
  a.threads = 1;
  b.threads = 2;
  const proto::RunSummary sa = run_training_job(spec, a), sb = run_training_job(spec, b);
  EXPECT_FALSE(sa.discrete_actions());
  EXPECT_EQ(sa.params_sha256(), sb.params_sha256());
  EXPECT_EQ(sa.rollout().episodes(), 2);
  EXPECT_EQ(sa.rollout().success_rate(), sb.rollout().success_rate());
  EXPECT_GT(sa.probe(0).held_out(), 0.0);  // an MSE
  std::filesystem::remove_all(a.out_dir);
  std::filesystem::remove_all(b.out_dir);
}

}  // namespace
}  // namespace laof::jobs
