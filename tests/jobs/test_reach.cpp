// `reach`: continuous actions, instructions, the instruction embedding of the latent policy, a
// whole job with a Gaussian latent.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "envs/generate.h"
#include "jobs/action_stage.h"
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

// Language (issue 18): with model.language bag_of_words the frozen instruction embedding
// conditions the FDM and the latent policy; the spec refuses it where there are no
// instructions.
TEST(Reach, LanguageConditionsTheFdmAndThePolicy) {
  TinyReach r;
  std::string text = reach_job(r.dir);
  const std::string lang = "unet_base: 4 language: \"bag_of_words\" text_dim: 8";
  text.replace(text.find("unet_base: 4"), std::string("unet_base: 4").size(), lang);
  const TrainingSetup s = training_setup(parse_spec(text));
  EXPECT_EQ(s.model.text_dim, 8);
  BatchData data(s);
  const TrainingSetup rs = data.resolved(s);
  ASSERT_EQ(rs.model.instructions, data.instructions());
  // The FDM's loss on one batch changes when only the instruction ids change.
  methods::LatentActionModel model(rs.model);
  const std::vector<float> p = model.store().init_params(2), buf = model.store().init_buffers(2);
  methods::Batch b = data.draw(Pool::kAll, 0, 0, 8);
  auto fdm_loss = [&](const methods::Batch& batch) {
    nn::Graph g(model.store(), p.data(), nullptr, buf.data(), nullptr, nn::Mode::kEval);
    return model.loss(g, batch).fdm;
  };
  const float base = fdm_loss(b);
  methods::Batch other = b;
  for (int& id : other.instruction) id = (id + 1) % static_cast<int>(data.instructions().size());
  EXPECT_NE(fdm_loss(other), base);
  other.instruction.pop_back();
  EXPECT_THROW(fdm_loss(other), std::invalid_argument);
  // Without language the FDM does not read them.
  const TrainingSetup plain = data.resolved(training_setup(parse_spec(reach_job(r.dir))));
  methods::LatentActionModel m0(plain.model);
  const std::vector<float> p0 = m0.store().init_params(2), b0 = m0.store().init_buffers(2);
  auto fdm0 = [&](const methods::Batch& batch) {
    nn::Graph g(m0.store(), p0.data(), nullptr, b0.data(), nullptr, nn::Mode::kEval);
    return m0.loss(g, batch).fdm;
  };
  methods::Batch shuffled = b;
  for (int& id : shuffled.instruction) id = (id + 1) % static_cast<int>(data.instructions().size());
  EXPECT_EQ(fdm0(shuffled), fdm0(b));
  // The policy reads e(instruction) through a [D, text_dim] map.
  LatentPolicy pi(rs.model, static_cast<int>(data.instructions().size()));
  EXPECT_EQ(pi.instruction.in, 8);
  EXPECT_THROW(LatentPolicy(s.model, static_cast<int>(data.instructions().size())),
               std::logic_error);  // no vocabulary: not built from the resolved setup
  // A whole job: the same bits on 1 and 2 threads, other bits than without language.
  RunOptions a, c, d;
  a.out_dir = test::temp_dir("reach_lang_a");
  c.out_dir = test::temp_dir("reach_lang_c");
  d.out_dir = test::temp_dir("reach_lang_d");
  a.threads = 1;
  c.threads = 2;
  const proto::RunSummary sa = run_training_job(parse_spec(text), a);
  const proto::RunSummary sc = run_training_job(parse_spec(text), c);
  const proto::RunSummary sd = run_training_job(parse_spec(reach_job(r.dir)), d);
  EXPECT_EQ(sa.params_sha256(), sc.params_sha256());
  EXPECT_NE(sa.params_sha256(), sd.params_sha256());
  for (const auto& dir : {a.out_dir, c.out_dir, d.out_dir}) std::filesystem::remove_all(dir);
}

// The stage-3 decoder with language reads concat(z, e(instruction)) (issue 18). Known answer:
// from a policy whose output is the same for every frame (all parameters zero), a decoder
// without the instruction can only fit the mean action; with it, each instruction's mean, so
// its fit of reach's actions (which head for the named object) must be better.
TEST(Reach, LanguageConditionsTheDecoder) {
  TinyReach r;
  auto decoder_mse = [&](bool language) {
    std::string text = reach_job(r.dir);
    text.replace(text.find("decoder { steps: 10"), std::string("decoder { steps: 10").size(),
                 "decoder { steps: 400");
    text.replace(text.find("action_ratio: 0.2"), std::string("action_ratio: 0.2").size(),
                 "action_ratio: 1");
    if (language)
      text.replace(text.find("unet_base: 4"), std::string("unet_base: 4").size(),
                   "unet_base: 4 language: \"bag_of_words\" text_dim: 8");
    const TrainingSetup s0 = training_setup(parse_spec(text));
    BatchData data(s0);
    const TrainingSetup s = data.resolved(s0);
    methods::LatentActionModel model(s.model);
    const std::vector<float> p = model.store().init_params(3), b = model.store().init_buffers(3);
    ActionStage stage(model, p, b, data, s);
    const LatentPolicy pi(s.model, static_cast<int>(data.instructions().size()));
    const std::vector<float> zero(static_cast<size_t>(pi.store.params.total()), 0.f);
    return stage.train_decoder_on_policy(pi, zero).train_score;
  };
  const double plain = decoder_mse(false), lang = decoder_mse(true);
  std::printf("decoder MSE from a constant latent: %.4f without the instruction, %.4f with\n",
              plain, lang);
  EXPECT_LT(lang, 0.9 * plain);
}

TEST(Reach, LanguageNeedsInstructions) {
  auto err = [](const std::string& text) -> std::string {
    try {
      TrainingSetup s = training_setup(parse_spec(text));
      BatchData data(s);
      data.resolved(s);
    } catch (const std::exception& e) {
      return e.what();
    }
    return "";
  };
  const std::string fish = test::tiny_fish();
  EXPECT_NE(err("training { data { dataset_dir: \"" + fish +
                "\" } steps: 1 model { image_size: 16 language: \"bag_of_words\" } }")
                .find("has no instructions"),
            std::string::npos);
  EXPECT_NE(err("training { data { synthetic: \"rolling_noise\" } steps: 1 model { language: "
                "\"bag_of_words\" } }")
                .find("not synthetic data"),
            std::string::npos);
  EXPECT_NE(err("training { data { dataset_dir: \"d\" } steps: 1 model { language: \"t5\" } }")
                .find("model.language 't5' is unknown"),
            std::string::npos);
  EXPECT_NE(err("training { data { dataset_dir: \"d\" } steps: 1 model { text_dim: 4 } }")
                .find("model.language is none"),
            std::string::npos);
}

}  // namespace
}  // namespace laof::jobs
