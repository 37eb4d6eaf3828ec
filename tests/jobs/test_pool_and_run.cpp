// The pooled flow target on a hand-made case; whole jobs: bitwise determinism across thread
// counts and a short run that must learn a latent above chance.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "jobs/run.h"
#include "jobs_test_util.h"
#include "methods/latent_action_model.h"
#include "nn/checkpoint.h"

namespace laof::jobs {
namespace {

test::TinyFishCleanup cleanup;

TEST(AgentMeanPool, HandCheckedCells) {
  // 4x4 image, k = 2: cell (0,0) has two coloured pixels, cell (1,1) one, the others none.
  nn::Tensor f = nn::Tensor::empty({1, 3, 4, 4});
  for (int64_t i = 0; i < f.size(); ++i) f[i] = -0.5f;
  auto set = [&](int y, int x, float r, float g, float b) {
    f[(0 * 4 + y) * 4 + x] = r;
    f[(1 * 4 + y) * 4 + x] = g;
    f[(2 * 4 + y) * 4 + x] = b;
  };
  set(0, 0, 0.5f, -0.5f, 0.1f);
  set(1, 1, 0.1f, 0.3f, -0.5f);
  set(3, 2, -0.2f, 0.0f, 0.4f);
  const nn::Tensor p = methods::agent_mean_pool(f, 2);
  ASSERT_EQ(p.dim(1), 12);
  // channel-major: [ch][cy][cx]
  EXPECT_FLOAT_EQ(p[0], 0.3f);   // r, cell (0,0): (0.5 + 0.1) / 2
  EXPECT_FLOAT_EQ(p[4], -0.1f);  // g, cell (0,0): (-0.5 + 0.3) / 2
  EXPECT_FLOAT_EQ(p[8], -0.2f);  // b, cell (0,0): (0.1 - 0.5) / 2
  EXPECT_FLOAT_EQ(p[1], -0.5f);  // r, cell (0,1): nothing moves -> black
  EXPECT_FLOAT_EQ(p[3], -0.2f);  // r, cell (1,1)
  EXPECT_FLOAT_EQ(p[11], 0.4f);  // b, cell (1,1)
  const nn::Tensor one = methods::agent_mean_pool(f, 1);
  EXPECT_FLOAT_EQ(one[0], (0.5f + 0.1f - 0.2f) / 3.f);
  EXPECT_THROW(methods::agent_mean_pool(f, 3), std::invalid_argument);
}

proto::JobSpec tiny_job(const std::string& method, int64_t steps) {
  return parse_spec(
      "name: \"t\" training { data { dataset_dir: \"" + test::tiny_fish() +
      "\" } model { method: \"" + method +
      "\" image_size: 16 impala_channels: [4, 8, 8] impala_features: 32 "
      "unet_base: 4 } steps: " +
      std::to_string(steps) +
      " batch_size: 16 micro_shards: 4 action_ratio: 0.1 optim { lr: 1e-3 } "
      "probe { steps: 200 fit_windows: 512 } "
      "distill { steps: 4 } decoder { steps: 20 episodes: 2 max_episode_steps: 10 } }");
}

TEST(Run, SameSpecGivesBitwiseTheSameResultWhateverTheThreads) {
  const proto::JobSpec spec = tiny_job("laof_action", 6);
  RunOptions a, b;
  a.out_dir = test::temp_dir("run_a");
  b.out_dir = test::temp_dir("run_b");
  a.threads = 1;
  b.threads = 2;
  const proto::RunSummary sa = run_training_job(spec, a);
  const proto::RunSummary sb = run_training_job(spec, b);
  EXPECT_EQ(sa.params_sha256(), sb.params_sha256());
  EXPECT_EQ(sa.probe(0).held_out(), sb.probe(0).held_out());
  EXPECT_EQ(sa.distill_loss(), sb.distill_loss());
  EXPECT_EQ(sa.rollout().mean_return(), sb.rollout().mean_return());
  EXPECT_EQ(sa.rollout().episodes(), 2);
  for (const char* f : {"spec.textproto", "summary.textproto", "metrics.jsonl",
                        "ckpt-6.safetensors", "policy.safetensors"})
    EXPECT_TRUE(std::filesystem::exists(a.out_dir + "/" + f)) << f;
  // Stage 1 from the checkpoint: stages 2 and 3 give the same result.
  RunOptions d = a;
  d.out_dir = test::temp_dir("run_d");
  d.stage1_checkpoint = a.out_dir + "/ckpt-6.safetensors";
  const proto::RunSummary sd = run_training_job(spec, d);
  EXPECT_EQ(sd.params_sha256(), sa.params_sha256());
  EXPECT_EQ(sd.distill_loss(), sa.distill_loss());
  EXPECT_EQ(sd.rollout().mean_return(), sa.rollout().mean_return());
  std::filesystem::remove_all(d.out_dir);
  // The same checkpoint into another method's model: an error that names the file.
  TrainingRun lapo(training_setup(tiny_job("lapo", 6)));
  const std::string ckpt = a.out_dir + "/ckpt-6.safetensors";
  try {
    lapo.load_parameters(ckpt);
    ADD_FAILURE() << "a laof_action checkpoint loaded into a lapo model";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find(ckpt), std::string::npos) << e.what();
  }
  TrainingRun same(training_setup(spec));
  EXPECT_EQ(same.load_parameters(ckpt), 6);
  EXPECT_EQ(same.trainer.steps_done(), 0);  // the step counter is the caller's
  // Another seed, other parameters.
  proto::JobSpec other = spec;
  other.mutable_training()->set_seed(2);
  RunOptions c = a;
  c.out_dir = test::temp_dir("run_c");
  EXPECT_NE(run_training_job(other, c).params_sha256(), sa.params_sha256());
  for (const auto& dir : {a.out_dir, b.out_dir, c.out_dir}) std::filesystem::remove_all(dir);
}

// Probing the IDM during stage 1 (probe.every) leaves training alone: the same parameters, bit
// for bit, and the same final probe as a run probed only at the end. (Checked when LAOF's
// codebook collapsed on fish seed 3 right after its step-1,000 probe: a coincidence.)
TEST(Run, ProbesDuringStageOneDoNotChangeIt) {
  proto::JobSpec spec = tiny_job("laof", 6);
  spec.mutable_training()->mutable_distill()->set_steps(0);
  proto::JobSpec probed = spec;
  probed.mutable_training()->mutable_probe()->set_every(2);
  RunOptions a, b;
  a.out_dir = test::temp_dir("probe_end");
  b.out_dir = test::temp_dir("probe_every");
  const proto::RunSummary sa = run_training_job(spec, a);
  const proto::RunSummary sb = run_training_job(probed, b);
  ASSERT_EQ(sa.probe_size(), 1);
  ASSERT_EQ(sb.probe_size(), 3);  // steps 2, 4 and 6
  EXPECT_EQ(sa.params_sha256(), sb.params_sha256());
  EXPECT_EQ(sa.probe(0).held_out(), sb.probe(2).held_out());
  EXPECT_EQ(sa.probe(0).distinct_latents(), sb.probe(2).distinct_latents());
  for (const auto& dir : {a.out_dir, b.out_dir}) std::filesystem::remove_all(dir);
}

// Every method runs a whole job on a dataset, the probe and stages 2-3 included. (laof_ae's
// IDM reads the flow, so its probe needs flow on the test windows: that once failed with
// "conv2d: x [] ..." at the final probe.)
TEST(Run, EveryMethodRunsAWholeJobOnADataset) {
  for (const char* m : {"lapo", "como", "como_flow", "laof", "laof_flowfdm", "laof_only_z",
                        "laof_only_zs", "laof_ae", "laom_action", "laof_action", "supervised"}) {
    RunOptions o;
    o.out_dir = test::temp_dir(std::string("every_") + m);
    o.threads = 2;
    const proto::RunSummary s = run_training_job(tiny_job(m, 2), o);
    ASSERT_EQ(s.probe_size(), 1) << m;
    EXPECT_GE(s.probe(0).held_out(), 0.0) << m;
    EXPECT_LE(s.probe(0).held_out(), 1.0) << m;
    // The floor (random-init IDM) is probed on the same windows.
    ASSERT_TRUE(s.has_floor()) << m;
    EXPECT_EQ(s.floor().step(), 0) << m;
    EXPECT_EQ(s.floor().n_held_out(), s.probe(0).n_held_out()) << m;
    EXPECT_EQ(s.probe(0).n_held_out(), s.test_windows()) << m << ": every test window is scored";
    EXPECT_GT(s.probe(0).n_fit(), 0) << m;
    const proto::ProbePoint& p = s.probe(0);
    if (std::string(m) == "supervised") {
      EXPECT_EQ(p.distinct_latents(), 0) << "no codebook";
    } else {
      EXPECT_GE(p.distinct_latents(), 1) << m;
      EXPECT_LE(p.distinct_latents(), p.n_held_out()) << m;
      EXPECT_GE(p.codes_per_slot(), p.min_codes_per_slot()) << m;
      EXPECT_LE(p.dead_codes(), 2 * 64) << m;
    }
    // The collapse flag (issue 19) says what the probe saw: set at this probe's step exactly
    // when the quantised latent took one value over the scored windows.
    EXPECT_EQ(s.codebook_collapsed_at(), p.distinct_latents() == 1 ? p.step() : 0)
        << m << ": " << p.distinct_latents();
    // The IDM's spread: a live trunk, a latent that moves.
    EXPECT_EQ(p.trunk_units(), 8 * 2 * 2) << m << ": the last stage's [c, h, w] flattened";
    EXPECT_LT(p.constant_trunk_units(), p.trunk_units()) << m;
    EXPECT_LT(p.constant_features(), 32) << m;
    EXPECT_GT(p.latent_std(), 0.0) << m;
    EXPECT_EQ(s.rollout().episodes(), 2) << m;
    std::filesystem::remove_all(o.out_dir);
  }
}

// The collapse seen on fish seed 3 (issue 19): every unit of the IDM's trunk constant, so the
// latent is one point and no codebook restart can split it. Here the trunk is killed by hand
// (every stage weight and bias zero) and the probe must say so in every figure it reports.
TEST(Run, ADeadIdmTrunkReadsAsOneConstantLatent) {
  proto::JobSpec spec = tiny_job("lapo", 2);
  spec.mutable_training()->mutable_distill()->set_steps(0);
  RunOptions a;
  a.out_dir = test::temp_dir("dead_trunk_a");
  const proto::RunSummary live = run_training_job(spec, a);
  TrainingRun run(training_setup(spec));
  nn::TrainingState st = nn::load_checkpoint(a.out_dir + "/ckpt-2.safetensors", run.model.store());
  int zeroed = 0;
  for (const nn::Slot& slot : run.model.store().params.slots())
    if (slot.name.rfind("idm.stage", 0) == 0) {
      std::fill_n(st.params.begin() + slot.offset, slot.size, 0.f);
      ++zeroed;
    }
  ASSERT_GT(zeroed, 0);
  const std::string dead_ckpt = a.out_dir + "/dead.safetensors";
  nn::save_checkpoint(dead_ckpt, run.model.store(), st);
  RunOptions b;
  b.out_dir = test::temp_dir("dead_trunk_b");
  b.stage1_checkpoint = dead_ckpt;
  const proto::RunSummary dead = run_training_job(spec, b);
  ASSERT_EQ(dead.probe_size(), 1);
  const proto::ProbePoint& p = dead.probe(0);
  EXPECT_EQ(p.latent_std(), 0.0);
  EXPECT_EQ(p.constant_trunk_units(), p.trunk_units());
  EXPECT_EQ(p.constant_features(), 32);
  EXPECT_EQ(p.distinct_latents(), 1);
  EXPECT_EQ(dead.codebook_collapsed_at(), p.step());
  // The live run it came from: neither figure at its limit.
  EXPECT_GT(live.probe(0).latent_std(), 0.0);
  EXPECT_LT(live.probe(0).constant_trunk_units(), live.probe(0).trunk_units());
  for (const auto& dir : {a.out_dir, b.out_dir}) std::filesystem::remove_all(dir);
}

// One run on the rolling-noise known answer at 8 px (batch 32, lr 1e-3, probe on 1,024 scored
// windows), `model` adding to the model spec.
proto::RunSummary run_rolling_noise(const std::string& method, int64_t steps,
                                    const std::string& model) {
  RunOptions o;
  o.out_dir = test::temp_dir("visible_" + method);
  const proto::RunSummary s = run_training_job(
      parse_spec("name: \"v\" training { data { synthetic: \"rolling_noise\" } model { method: \"" +
                 method + "\" image_size: 8 impala_features: 64 " + model +
                 " } steps: " + std::to_string(steps) +
                 " batch_size: 32 micro_shards: 4 optim { lr: 1e-3 } probe { steps: 600 "
                 "samples: 1024 fit_windows: 2048 } }"),
      o);
  std::filesystem::remove_all(o.out_dir);
  return s;
}

// A task whose answer is known and visible (rolling noise: o_t+1 is o_t shifted one pixel in
// one of 4 directions): the supervised ceiling reads the action almost perfectly on windows it
// never saw, LAPO's latent is far above the floor (the same IDM at its random init), and the
// floor is far below the ceiling, so the benchmark's machinery can tell learning from chance.
TEST(Run, FloorMethodAndCeilingOnAVisibleKnownAnswer) {
  auto run = [](const std::string& method, int64_t steps) {
    return run_rolling_noise(method, steps, "impala_channels: [8, 16, 16] unet_base: 4");
  };
  const proto::RunSummary lapo = run("lapo", 1000), sup = run("supervised", 600);
  const double floor = lapo.floor().held_out(), ceiling = sup.probe(0).held_out();
  const double method = lapo.probe(0).held_out();
  std::printf(
      "rolling noise: floor %.3f, lapo %.3f (%d distinct latents), ceiling %.3f, chance %.3f\n",
      floor, method, lapo.probe(0).distinct_latents(), ceiling, lapo.probe(0).chance());
  EXPECT_GT(ceiling, 0.9);
  EXPECT_GT(ceiling - floor, 0.4);
  EXPECT_GT(method, floor + 0.1);
  // Without dead-code restarts (model.vq_restart=0) this run ends with 5 distinct quantised
  // latents over the 1,024 scored windows (1 for most of training); with them, about 200.
  EXPECT_GT(lapo.probe(0).distinct_latents(), 50) << "the codebook collapsed";
}

// The same known answer with the transformer backbone (issue 18): the spatio-temporal IDM
// learns to read the action from true labels (the supervised ceiling), LAPO's latent carries
// it with a live codebook, and LAOF's flow decoder, a spatial transformer, drives its latent
// to the answer. Unlike the CNN's, this IDM's floor is high here (0.90: the random-init
// temporal attention already separates the four shifts for the probe's MLP), and LAPO ends
// below it (0.71): on this task LAPO's objective does not keep what the random features
// show. The floor is printed, not asserted against.
TEST(Run, TransformerBackboneOnAVisibleKnownAnswer) {
  auto run = [](const std::string& method, int64_t steps) {
    return run_rolling_noise(
        method, steps,
        "backbone: \"st_transformer\" transformer { patch: 2 dim: 32 heads: 2 depth: 1 }");
  };
  const proto::RunSummary sup = run("supervised", 600), lapo = run("lapo", 1000),
                          laof = run("laof", 1000);
  const double floor = lapo.floor().held_out();
  std::printf("rolling noise, st_transformer: floor %.3f, lapo %.3f, laof %.3f, ceiling %.3f\n",
              floor, lapo.probe(0).held_out(), laof.probe(0).held_out(), sup.probe(0).held_out());
  const double chance = lapo.probe(0).chance();
  EXPECT_GT(sup.probe(0).held_out(), 0.8);
  EXPECT_GT(lapo.probe(0).held_out(), chance + 0.2);
  EXPECT_GT(laof.probe(0).held_out(), 0.95);
  EXPECT_GT(laof.probe(0).held_out(), floor);
  EXPECT_GT(lapo.probe(0).distinct_latents(), 50) << "the codebook collapsed";
}

}  // namespace
}  // namespace laof::jobs
