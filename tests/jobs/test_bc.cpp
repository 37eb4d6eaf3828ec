// Behaviour cloning (model.method bc, issue 15 part 1): the stage-2 IMPALA policy trained on
// the true action of o_t, the upper bound of stage 3. Its loss is the existing cross-entropy
// (finite-difference checked in tests/nn/test_ops_gradcheck.cpp), so the tests here check what
// is new: it learns an action that o_t shows, its step is bitwise independent of the threads,
// a whole `laof train` job runs without stage 1 and rolls out, and bad specs are refused. Also
// the paper's stage-3 decoder (decoder.input policy, issue 15 item 3), on the same data.
// GCC 12 at -O3 reports a null dereference inside make_trajectory's vector::resize that cannot
// happen (see tests/data/paper_layout_util.h); the warning is off for this file.
#pragma GCC diagnostic ignored "-Wnull-dereference"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <functional>
#include <set>
#include <string>
#include <vector>

#include "common/error_of.h"
#include "data/trajectory_file.h"
#include "data_test_util.h"
#include "jobs/action_stage.h"
#include "jobs/dataset_batches.h"
#include "jobs/latent_policy.h"
#include "jobs/run.h"
#include "jobs_test_util.h"

namespace laof::jobs {

using laof::test::error_of;

namespace {

namespace fs = std::filesystem;

test::TinyFishCleanup cleanup;

constexpr int kSize = 8;

// 24 trajectories of 40 frames of 8 px noise in which the quadrant a_t (0..3: top-left,
// top-right, bottom-left, bottom-right) of frame t is painted white: o_t shows its action.
// The trajectories whose group ("demo<k>") is in `shifted` get the label a_t + 1 mod 4
// instead: labels that contradict their frames.
void write_visible(const std::string& d, const std::set<std::string>& shifted) {
  fs::create_directories(d);
  std::vector<data::Trajectory> ts;
  for (int k = 1; k <= 24; ++k) {
    data::Trajectory t = data::test::make_trajectory(k, 40, kSize, kSize, false, false, 5);
    const bool shift = shifted.count("demo" + std::to_string(k)) > 0;
    for (int i = 0; i < t.T; ++i) {
      const int a = static_cast<int>(t.ta[static_cast<size_t>(i)] % 4);
      t.ta[static_cast<size_t>(i)] = shift ? (a + 1) % 4 : a;
      uint8_t* f = t.obs.data() + static_cast<size_t>(i) * kSize * kSize * 3;
      for (int y = 0; y < kSize / 2; ++y)
        for (int x = 0; x < kSize / 2; ++x)
          for (int c = 0; c < 3; ++c)
            f[((y + kSize / 2 * (a / 2)) * kSize + x + kSize / 2 * (a % 2)) * 3 + c] = 255;
    }
    ts.push_back(std::move(t));
  }
  data::write_trajectory_file(d + "/visible.hdf5", {}, ts);
}

const std::string& visible_dataset() {
  static const std::string dir = [] {
    const std::string d = test::temp_dir("bc_visible");
    write_visible(d, {});
    return d;
  }();
  return dir;
}

std::string bc_spec_text(const std::string& dir, double action_ratio, int64_t steps) {
  return "name: \"bc\" training { data { dataset_dir: \"" + dir +
         "\" test_fraction: 0.25 split_seed: 1 } model { method: \"bc\" image_size: 8 "
         "impala_channels: [8, 16, 16] impala_features: 64 } batch_size: 32 micro_shards: 4 "
         "action_ratio: " +
         std::to_string(action_ratio) + " distill { steps: " + std::to_string(steps) +
         " lr: 1e-3 } }";
}

// The known answer: the action is visible in o_t, so BC reads it on test windows it never saw
// (chance is about 0.25 before training).
TEST(Bc, LearnsAnActionVisibleInTheFrameOnHeldOutWindows) {
  TrainingRun run(training_setup(parse_spec(bc_spec_text(visible_dataset(), 1.0, 300))));
  ASSERT_EQ(run.setup.model.num_actions, 4);
  ASSERT_GT(run.data->windows(Pool::kTest), 100);
  EXPECT_EQ(run.data->windows(Pool::kLabelled), run.data->windows(Pool::kAll))
      << "action_ratio 1: every training window is labelled";
  Distiller bc(run.model, run.trainer.params(), run.trainer.buffers(), *run.data, run.setup, 2);
  ASSERT_TRUE(bc.behaviour_cloning());
  const Distiller::ActionScore before = bc.action_score(Pool::kTest, 0, 7);
  EXPECT_EQ(before.windows, run.data->windows(Pool::kTest));
  for (int i = 0; i < 300; ++i) bc.step();
  const Distiller::ActionScore after = bc.action_score(Pool::kTest, 0, 7);
  std::printf("bc on visible actions: held-out accuracy %.3f before, %.3f after 300 steps\n",
              before.score, after.score);
  EXPECT_LT(before.score, 0.5);
  EXPECT_GT(after.chance, 0.2);  // four actions drawn uniformly: about 0.25 each
  EXPECT_LT(after.chance, 0.4);
  EXPECT_GT(after.score, 0.95);
}

TEST(Bc, ShardedStepsAreBitwiseIndependentOfThreads) {
  for (const double ratio : {1.0, 0.3}) {
    const TrainingSetup s = training_setup(parse_spec(bc_spec_text(visible_dataset(), ratio, 8)));
    TrainingRun run(s);
    Distiller one(run.model, run.trainer.params(), run.trainer.buffers(), *run.data, run.setup, 1);
    Distiller two(run.model, run.trainer.params(), run.trainer.buffers(), *run.data, run.setup, 2);
    ASSERT_EQ(one.params(), two.params());
    for (int i = 0; i < 8; ++i) {
      const DistillMetrics a = one.step(), b = two.step();
      EXPECT_EQ(a.loss, b.loss) << "step " << i << " ratio " << ratio;
      EXPECT_EQ(a.grad_norm, b.grad_norm) << "step " << i << " ratio " << ratio;
    }
    EXPECT_TRUE(one.params() == two.params()) << "ratio " << ratio;
    // The head is the action space: 4 outputs.
    EXPECT_EQ(one.policy().head.out, 4);
  }
}

// BC on the labelled subset only (issue 15 item 1) learns from that subset alone. Every other
// training trajectory's labels are shifted (a + 1 mod 4, contradicting its frames): at
// action_ratio 0.25 BC still reads the true action on the test split; on every window (ratio
// 1) it learns the shifted labels of the majority, so the shift is what the first run avoided.
TEST(Bc, LearnsFromTheLabelledSubsetOnly) {
  const double ratio = 0.25;
  std::set<std::string> labelled, test_split, train_split;
  {
    TrainingRun run(training_setup(parse_spec(bc_spec_text(visible_dataset(), ratio, 1))));
    const data::Dataset& ds = run.data->dataset();
    const auto train = ds.trajectories(run.setup.data.train_split);
    for (size_t i : run.data->labelled_trajectories()) labelled.insert(train[i].group);
    for (const auto& r : train) train_split.insert(r.group);
    for (const auto& r : ds.trajectories(run.setup.data.test_split)) test_split.insert(r.group);
  }
  ASSERT_FALSE(labelled.empty());
  ASSERT_LT(labelled.size(), train_split.size() / 2);
  ASSERT_FALSE(test_split.empty());
  std::set<std::string> shifted;
  for (const std::string& g : train_split)
    if (!labelled.count(g)) shifted.insert(g);
  const std::string dir = test::temp_dir("bc_shifted");
  write_visible(dir, shifted);
  const auto held_out = [&](double r) {
    TrainingRun run(training_setup(parse_spec(bc_spec_text(dir, r, 300))));
    std::set<std::string> now;
    const auto train = run.data->dataset().trajectories(run.setup.data.train_split);
    for (size_t i : run.data->labelled_trajectories()) now.insert(train[i].group);
    EXPECT_EQ(now, r < 1 ? labelled : train_split) << "the same split and subset";
    Distiller bc(run.model, run.trainer.params(), run.trainer.buffers(), *run.data, run.setup, 2);
    for (int i = 0; i < 300; ++i) bc.step();
    return bc.action_score(Pool::kTest, 0, 7).score;
  };
  const double subset = held_out(ratio), all = held_out(1.0);
  std::printf(
      "bc with the other trajectories' labels shifted: held-out accuracy %.3f on the "
      "labelled subset (%zu of %zu trajectories), %.3f on every window\n",
      subset, labelled.size(), train_split.size(), all);
  EXPECT_GT(subset, 0.9);
  EXPECT_LT(all, 0.5);
}

// A whole job as `laof train` runs it: no stage 1, a held-out accuracy, rollouts of the BC
// policy's own actions in the dataset's environment (fish).
TEST(Bc, RunsAWholeJobWithoutStageOne) {
  RunOptions o;
  o.out_dir = test::temp_dir("bc_job");
  o.threads = 2;
  const proto::JobSpec spec =
      parse_spec("name: \"t\" training { data { dataset_dir: \"" + test::tiny_fish() +
                 "\" } model { method: \"bc\" image_size: 16 impala_channels: [4, 8, 8] "
                 "impala_features: 32 } steps: 100 batch_size: 16 micro_shards: 4 "
                 "distill { steps: 4 } decoder { episodes: 2 max_episode_steps: 10 } }");
  const proto::RunSummary s = run_training_job(spec, o);
  EXPECT_EQ(s.method(), "bc");
  EXPECT_EQ(s.stage1_steps(), 0);
  EXPECT_EQ(s.probe_size(), 0);
  EXPECT_FALSE(s.has_floor());
  EXPECT_EQ(s.resolved_spec().training().steps(), 0) << "the stage-1 steps are not run";
  EXPECT_EQ(s.labelled_windows(), s.train_windows()) << "bc defaults to every label";
  EXPECT_EQ(s.distill_steps(), 4);
  EXPECT_EQ(s.bc_test_windows(), s.test_windows());
  EXPECT_GE(s.bc_test_score(), 0.0);
  EXPECT_LE(s.bc_test_score(), 1.0);
  EXPECT_EQ(s.rollout().episodes(), 2);
  EXPECT_TRUE(fs::exists(o.out_dir + "/policy.safetensors"));
  EXPECT_FALSE(fs::exists(o.out_dir + "/ckpt-0.safetensors"));
  // A stage-1 checkpoint has nothing to feed: refused, not ignored.
  RunOptions c = o;
  c.stage1_checkpoint = o.out_dir + "/policy.safetensors";
  EXPECT_NE(error_of([&] { run_training_job(spec, c); }).find("bc has no stage 1"),
            std::string::npos);
  fs::remove_all(o.out_dir);
}

TEST(Bc, SpecErrorsNameTheReason) {
  const std::string dir = visible_dataset();
  EXPECT_NE(error_of([&] {
              training_setup(parse_spec(bc_spec_text(dir, 1.0, 0)));
            }).find("bc trains its policy in stage 2 on true actions: distill.steps must be > 0"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              training_setup(parse_spec(bc_spec_text(dir, 0.0, 10)));
            }).find("bc trains on labelled batches: action_ratio must be > 0"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              training_setup(parse_spec(
                  "training { data { synthetic: \"rolling_noise\" } model { method: \"bc\" } "
                  "distill { steps: 10 } }"));
            }).find("stages 2 and 3 need a dataset_dir"),
            std::string::npos);
  // No action_ratio: every label (the upper bound); stage-1 steps may be left out.
  const TrainingSetup s =
      training_setup(parse_spec("training { data { dataset_dir: \"" + dir +
                                "\" } model { method: \"bc\" } distill { steps: 10 } }"));
  EXPECT_EQ(s.action_ratio, 1.0);
  EXPECT_EQ(s.steps, 0);
}

// The paper's decoder is fitted on the latent policy's pi(o_t), the current one on the IDM's
// latent. The known answer: o_t shows its action (a painted quadrant), the IDM is dead (every
// trunk weight zero: one latent for every window) and the policy is its random init. Fitted on
// the IDM's latent the decoder can only guess the majority action; fitted on pi(o_t), whose
// random features still tell the four quadrants apart, it reads the action.
TEST(Decoder, ThePapersDecoderIsFittedOnThePolicysLatent) {
  const std::string dir = visible_dataset();
  TrainingRun run(training_setup(parse_spec(
      "name: \"d\" training { data { dataset_dir: \"" + dir +
      "\" test_fraction: 0.25 split_seed: 1 } model { method: \"lapo\" image_size: 8 "
      "impala_channels: [8, 16, 16] impala_features: 64 unet_base: 4 } steps: 1 batch_size: 32 "
      "micro_shards: 4 action_ratio: 1 distill { steps: 1 } decoder { steps: 400 } }")));
  std::vector<float> dead = run.trainer.params();
  for (const nn::Slot& slot : run.model.store().params.slots())
    if (slot.name.rfind("idm.stage", 0) == 0)
      std::fill_n(dead.begin() + slot.offset, slot.size, 0.f);
  Distiller policy(run.model, dead, run.trainer.buffers(), *run.data, run.setup, 1);
  ActionStage on_idm(run.model, dead, run.trainer.buffers(), *run.data, run.setup);
  ActionStage on_policy(run.model, dead, run.trainer.buffers(), *run.data, run.setup);
  const DecoderResult a = on_idm.train_decoder();
  const DecoderResult b = on_policy.train_decoder_on_policy(policy.policy(), policy.params());
  std::printf("decoder train accuracy: %.3f on the dead IDM's latent, %.3f on pi(o_t)\n",
              a.train_score, b.train_score);
  EXPECT_EQ(a.labelled_windows, run.data->windows(Pool::kLabelled));
  EXPECT_LT(a.train_score, 0.4);  // four actions drawn uniformly: the majority is about 0.25
  EXPECT_GT(b.train_score, 0.9);
  // Composed with the policy and scored on test windows it never saw, as bc is scored: the
  // paper's decoder reads the action there too, the other one guesses.
  const ActionScore ta = on_idm.test_score(policy.policy(), policy.params(), 0);
  const ActionScore tb = on_policy.test_score(policy.policy(), policy.params(), 0);
  std::printf("composed policy held-out accuracy: %.3f (idm-fitted), %.3f (pi-fitted)\n", ta.score,
              tb.score);
  EXPECT_EQ(ta.windows, run.data->windows(Pool::kTest));
  EXPECT_LT(ta.score, 0.4);
  EXPECT_GT(tb.score, 0.9);
  // Fitting again starts from the same initial weights: the same answer.
  EXPECT_EQ(on_policy.train_decoder_on_policy(policy.policy(), policy.params()).train_score,
            b.train_score);
}

// decoder.input through a whole job: "both" reports each decoder's rollouts, "policy" alone
// makes the paper's decoder the summary's rollout, anything else is refused by name.
TEST(Decoder, InputBothReportsEachDecoder) {
  auto spec = [](const std::string& input) {
    return parse_spec("name: \"t\" training { data { dataset_dir: \"" + test::tiny_fish() +
                      "\" } model { method: \"lapo\" image_size: 16 impala_channels: [4, 8, 8] "
                      "impala_features: 32 unet_base: 4 } steps: 2 batch_size: 16 "
                      "micro_shards: 4 action_ratio: 0.1 probe { steps: 20 fit_windows: 256 } "
                      "distill { steps: 4 } decoder { steps: 20 episodes: 2 max_episode_steps: "
                      "10 input: \"" +
                      input + "\" } }");
  };
  RunOptions o;
  o.out_dir = test::temp_dir("decoder_both");
  const proto::RunSummary both = run_training_job(spec("both"), o);
  EXPECT_EQ(both.resolved_spec().training().decoder().input(), "both");
  EXPECT_EQ(both.rollout().episodes(), 2);
  EXPECT_EQ(both.rollout_policy_decoder().episodes(), 2);
  EXPECT_EQ(both.decoder_test_windows(), both.test_windows());
  EXPECT_GE(both.decoder_test_score(), 0.0);
  EXPECT_LE(both.decoder_policy_test_score(), 1.0);
  RunOptions p = o;
  p.out_dir = test::temp_dir("decoder_policy");
  const proto::RunSummary policy = run_training_job(spec("policy"), p);
  EXPECT_EQ(policy.rollout().mean_return(), both.rollout_policy_decoder().mean_return());
  EXPECT_EQ(policy.decoder_train_score(), both.decoder_policy_train_score());
  EXPECT_EQ(policy.params_sha256(), both.params_sha256());
  RunOptions i = o;
  i.out_dir = test::temp_dir("decoder_idm");
  const proto::RunSummary idm = run_training_job(spec(""), i);
  EXPECT_EQ(idm.resolved_spec().training().decoder().input(), "idm");
  EXPECT_EQ(idm.rollout().mean_return(), both.rollout().mean_return());
  EXPECT_EQ(idm.decoder_train_score(), both.decoder_train_score());
  EXPECT_FALSE(idm.has_rollout_policy_decoder());
  EXPECT_NE(error_of([&] {
              training_setup(spec("latent"));
            }).find("decoder.input: 'latent' is not one of idm, policy, both"),
            std::string::npos);
  for (const auto& d : {o.out_dir, p.out_dir, i.out_dir}) fs::remove_all(d);
}

}  // namespace
}  // namespace laof::jobs
