// PPO (jobs/ppo.h, issue 15 item 5). Its loss is finite-difference checked with the other ops
// (tests/nn/test_ops_gradcheck.cpp); here: GAE by hand, the known answer (a bandit whose best
// action the frame shows: PPO must find it), bitwise independence of the thread count, loading
// a stage-2 policy by slot name, and a whole job in a task environment.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "common/error_of.h"
#include "io/files.h"
#include "jobs/latent_policy.h"
#include "jobs/ppo.h"
#include "jobs/ppo_job.h"
#include "jobs/run.h"
#include "jobs_test_util.h"
#include "nn/ops/loss.h"
#include "nn/rng.h"

namespace laof::jobs {
namespace {

using laof::test::error_of;
namespace fs = std::filesystem;

test::TinyFishCleanup cleanup;

constexpr int kSize = 8, kActions = 4, kLength = 8;

// The frame is one of four colours, drawn anew every step; the action equal to the colour's
// index earns 1, any other 0. Episodes of kLength steps: the best return is 8, a uniform
// policy's 2.
class ColourBandit : public PpoEnv {
 public:
  void reset(uint64_t seed) override {
    seed_ = seed;
    t_ = 0;
    ret_ = 0;
    draw();
  }
  void observe(float* chw) const override { paint(colour_, chw); }
  static void paint(int colour, float* chw) {
    static const float rgb[kActions][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
    for (int c = 0; c < 3; ++c)
      for (int i = 0; i < kSize * kSize; ++i) chw[c * kSize * kSize + i] = rgb[colour][c];
  }
  Step step(int action) override {
    const float r = action == colour_ ? 1.f : 0.f;
    ret_ += r;
    ++t_;
    draw();
    return {r, t_ >= kLength};
  }
  double episode_return() const override { return ret_; }

 private:
  void draw() {
    nn::CounterRng rng(seed_, {static_cast<uint64_t>(t_)});
    colour_ = static_cast<int>(rng.uniform_index(kActions));
  }
  uint64_t seed_ = 0;
  int t_ = 0, colour_ = 0;
  double ret_ = 0;
};

methods::ModelConfig tiny_model() {
  methods::ModelConfig m;
  m.image_size = kSize;
  m.impala_channels = {4, 8, 8};
  m.impala_features = 32;
  m.num_actions = kActions;
  return m;
}

PpoConfig tiny_config(int64_t iterations) {
  PpoConfig c;
  c.iterations = iterations;
  c.envs = 16;
  c.horizon = 32;
  c.minibatches = 4;
  c.micro_shards = 4;
  c.lr = 3e-3f;
  return c;
}

PpoEnvFactory bandits() {
  return [] { return std::unique_ptr<PpoEnv>(new ColourBandit); };
}

TEST(Ppo, GaeByHand) {
  // gamma 0.5, lambda 1: the discounted reward-to-go minus the value, cut at the done flag.
  const float r[4] = {1, 0, 2, 1}, v[4] = {0.5f, 0.25f, 1, 0};
  const char done[4] = {0, 1, 0, 0};
  float adv[4], ret[4];
  gae(r, v, done, 4, 4.f, 0.5f, 1.f, adv, ret);
  // Returns: t=3: 1 + 0.5 * 4 = 3; t=2: 2 + 0.5 * 3 = 3.5; t=1: 0 (done); t=0: 1 + 0.5 * 0 = 1.
  const float want[4] = {1.f, 0.f, 3.5f, 3.f};
  for (int t = 0; t < 4; ++t) {
    EXPECT_FLOAT_EQ(ret[t], want[t]) << t;
    EXPECT_FLOAT_EQ(adv[t], want[t] - v[t]) << t;
  }
  // lambda 0: the one-step TD error.
  gae(r, v, done, 4, 4.f, 0.5f, 0.f, adv, ret);
  EXPECT_FLOAT_EQ(adv[0], 1.f + 0.5f * 0.25f - 0.5f);
  EXPECT_FLOAT_EQ(adv[1], 0.f - 0.25f);
  EXPECT_FLOAT_EQ(adv[3], 1.f + 0.5f * 4.f - 0.f);
}

// The known answer: the frame shows which action pays. From the near-uniform initial policy
// (return about 2 of 8) PPO must reach nearly every reward.
TEST(Ppo, LearnsTheActionTheFrameShows) {
  Ppo ppo(tiny_model(), kActions, tiny_config(30), bandits(), 2);
  PpoIteration first, last;
  for (int i = 0; i < 30; ++i) {
    const PpoIteration it = ppo.iterate();
    if (i == 0) first = it;
    last = it;
  }
  std::printf(
      "ppo on the colour bandit: episode return %.2f -> %.2f (of 8), entropy %.3f -> %.3f\n",
      first.mean_episode_return, last.mean_episode_return, first.stats.entropy, last.stats.entropy);
  EXPECT_EQ(last.env_steps, 30 * 16 * 32);
  EXPECT_EQ(last.episodes_ended, 16 * 32 / kLength);
  EXPECT_LT(first.mean_episode_return, 3.0);
  EXPECT_GT(last.mean_episode_return, 7.0);
  EXPECT_LT(last.stats.entropy, first.stats.entropy);
  // The greedy policy reads the colour.
  nn::Tensor obs = nn::Tensor::empty({kActions, 3, kSize, kSize});
  for (int c = 0; c < kActions; ++c)
    ColourBandit::paint(c, obs.data() + static_cast<int64_t>(c) * 3 * kSize * kSize);
  const std::vector<int> pick = nn::argmax_rows(ppo.logits(obs));
  for (int c = 0; c < kActions; ++c) EXPECT_EQ(pick[static_cast<size_t>(c)], c) << c;
}

TEST(Ppo, BitwiseIndependentOfThreads) {
  Ppo one(tiny_model(), kActions, tiny_config(3), bandits(), 1);
  Ppo two(tiny_model(), kActions, tiny_config(3), bandits(), 2);
  for (int i = 0; i < 3; ++i) {
    const PpoIteration a = one.iterate(), b = two.iterate();
    EXPECT_EQ(a.loss, b.loss) << i;
    EXPECT_EQ(a.mean_episode_return, b.mean_episode_return) << i;
  }
  EXPECT_TRUE(one.params() == two.params());
  PpoConfig other = tiny_config(3);
  other.seed = 2;
  Ppo three(tiny_model(), kActions, other, bandits(), 2);
  three.iterate();
  EXPECT_FALSE(three.params() == one.params()) << "another seed, other actions";
}

// The service's path (server/coordinator/ppo_driver.h): each rollout group computed by a
// separate PpoModel from the copies' states alone, samples and slices through their wire
// forms, micro-shard gradients summed in shard order -- bitwise iterate().
TEST(Ppo, AnIterationInPartsThroughTheWireFormsIsIterate) {
  PpoConfig c = tiny_config(3);
  c.envs = 24;     // groups of 16 and 8
  c.horizon = 12;  // episodes of 8 steps end and begin inside an iteration
  c.micro_shards = 3;
  Ppo whole(tiny_model(), kActions, c, bandits(), 2);
  Ppo parts(tiny_model(), kActions, c, bandits(), 1);
  const PpoModel worker(tiny_model(), kActions, c, bandits());
  const int obs = 3 * kSize * kSize;
  for (int i = 0; i < 3; ++i) {
    const PpoIteration a = whole.iterate();
    ASSERT_EQ(worker.groups(), 2);
    for (int g = 0; g < worker.groups(); ++g) {
      const PpoGroupSamples s = worker.rollout(parts.params().data(), i, g, parts.copies(g));
      parts.accept(g, PpoGroupSamples::from_flat(s.flat(), s.first, s.count, s.horizon, obs,
                                                 kActions, static_cast<int64_t>(s.ended.size())));
    }
    parts.begin_update();
    while (parts.updates_done() < parts.updates()) {
      std::vector<float> wire;
      const std::vector<PpoSlice> sl = parts.slices();
      for (const PpoSlice& x : sl) x.append_flat(wire);
      nn::ShardBuffers total;
      for (int k = 0; k < c.micro_shards; ++k) {
        nn::ShardBuffers b;
        b.reset(worker.net().store, PpoModel::kMetrics);
        const int n = sl[0].n;
        worker.shard_gradient(
            parts.params().data(),
            PpoSlice::from_flat(wire.data() + k * PpoSlice::flat_size(n, obs), n, obs, kActions),
            1.f / static_cast<float>(c.micro_shards), b);
        if (k == 0) {
          total = b;
        } else {
          for (size_t j = 0; j < b.grads.size(); ++j) total.grads[j] += b.grads[j];
          for (size_t j = 0; j < b.metrics.size(); ++j) total.metrics[j] += b.metrics[j];
        }
      }
      parts.apply(total);
    }
    const PpoIteration b = parts.end_iteration();
    EXPECT_EQ(a.loss, b.loss) << i;
    EXPECT_EQ(a.episodes_ended, b.episodes_ended) << i;
    EXPECT_EQ(a.mean_episode_return, b.mean_episode_return) << i;
    EXPECT_TRUE(whole.params() == parts.params()) << i;
  }
  EXPECT_GT(parts.copies(0)[0].episode, 0u) << "episodes ended";
  EXPECT_FALSE(parts.copies(1)[0].actions.empty()) << "an episode in progress is replayed";
}

// A replay that does not reach the state it should (an environment that is not a function of
// its seed and actions) is an error, and so are samples or slices of the wrong shape.
TEST(Ppo, ReplaysAndWireFormsAreChecked) {
  PpoConfig c = tiny_config(1);
  const PpoModel m(tiny_model(), kActions, c, bandits());
  PpoCopy c8;
  c8.actions.assign(kLength, 0);  // the episode ends on its 8th step
  std::vector<PpoCopy> copies(16);
  copies[3] = c8;
  EXPECT_NE(error_of([&] {
              (void)m.rollout(nullptr, 0, 0, copies);
            }).find("replaying copy 3 ended its episode after 8 of 8 actions"),
            std::string::npos);
  copies[3].actions = {0, 9};
  EXPECT_NE(error_of([&] { (void)m.rollout(nullptr, 0, 0, copies); }).find("replayed action 9"),
            std::string::npos);
  copies.pop_back();
  EXPECT_NE(error_of([&] { (void)m.rollout(nullptr, 0, 0, copies); }).find("has 16 copies"),
            std::string::npos);
  const int obs = 3 * kSize * kSize;
  std::vector<float> flat(static_cast<size_t>(PpoGroupSamples::flat_size(16, 32, obs, 0)), 0.f);
  EXPECT_NO_THROW(PpoGroupSamples::from_flat(flat, 0, 16, 32, obs, kActions, 0));
  EXPECT_NE(error_of([&] {
              PpoGroupSamples::from_flat(flat, 0, 16, 32, obs, kActions, 2);
            }).find("expected"),
            std::string::npos);
  flat[static_cast<size_t>(16 * 32 * obs + 3 * 16 * 32)] = 4.f;  // the first action
  EXPECT_NE(error_of([&] {
              PpoGroupSamples::from_flat(flat, 0, 16, 32, obs, kActions, 0);
            }).find("action 4.000000 at sample 0 is not one of the 4 actions"),
            std::string::npos);
  std::vector<float> slice(static_cast<size_t>(PpoSlice::flat_size(2, obs)), 0.f);
  slice[static_cast<size_t>(2 * obs + 1)] = 0.5f;
  EXPECT_NE(error_of([&] {
              PpoSlice::from_flat(slice.data(), 2, obs, kActions);
            }).find("action 0.500000 at sample 1"),
            std::string::npos);
}

TEST(Ppo, LoadsTheLatentPolicysEncoderAndHeadByName) {
  const methods::ModelConfig m = tiny_model();
  const LatentPolicy policy(m, 0);
  std::vector<float> p = policy.store.init_params(7);
  Ppo ppo(m, kActions, tiny_config(1), bandits(), 1);
  const std::vector<float> before = ppo.params();
  const int n = ppo.load_by_name(policy.store, p);
  EXPECT_EQ(n, policy.store.params.count()) << "every slot of the policy is in the network";
  for (const nn::Slot& s : policy.store.params.slots()) {
    const nn::Slot& t = ppo.net().store.params.slot(ppo.net().store.params.find(s.name));
    EXPECT_TRUE(std::equal(p.begin() + s.offset, p.begin() + s.offset + s.size,
                           ppo.params().begin() + t.offset))
        << s.name;
  }
  const nn::Slot& actor = ppo.net().store.params.slot(ppo.net().actor.w);
  EXPECT_TRUE(std::equal(before.begin() + actor.offset, before.begin() + actor.offset + actor.size,
                         ppo.params().begin() + actor.offset))
      << "the new heads keep their init";
  p.pop_back();
  EXPECT_NE(error_of([&] { ppo.load_by_name(policy.store, p); }).find("parameters for a layout"),
            std::string::npos);
  PpoConfig bad = tiny_config(1);
  bad.minibatches = 3;
  EXPECT_NE(error_of([&] {
              Ppo x(m, kActions, bad, bandits(), 1);
            }).find("do not split into 3 minibatches"),
            std::string::npos);
}

// A whole job in a task environment (fish on the tiny dataset's manifest), from scratch and
// fine-tuned from a stage-2 policy of the same spec: summaries, logs and refusals.
TEST(Ppo, RunsAJobFromScratchAndFromAPolicy) {
  const std::string model =
      "model { method: \"lapo\" image_size: 16 impala_channels: [4, 8, 8] impala_features: 32 "
      "unet_base: 4 }";
  const std::string training = "training { data { dataset_dir: \"" + test::tiny_fish() + "\" } " +
                               model +
                               " steps: 2 batch_size: 16 micro_shards: 4 action_ratio: 0.1 "
                               "probe { steps: 20 fit_windows: 256 } distill { steps: 4 } "
                               "decoder { steps: 20 episodes: 2 max_episode_steps: 10 } }";
  RunOptions ro;
  ro.out_dir = test::temp_dir("ppo_stage2");
  (void)run_training_job(parse_spec("name: \"t\" " + training), ro);
  const std::string policy = ro.out_dir + "/policy.safetensors";
  ASSERT_TRUE(fs::exists(policy));
  auto job = [&](const std::string& ckpt) {
    return parse_spec("name: \"p\" ppo { " + training + " policy_checkpoint: \"" + ckpt +
                      "\" env_steps: 1024 envs: 16 horizon: 32 max_episode_steps: 20 }");
  };
  PpoRunOptions a;
  a.out_dir = test::temp_dir("ppo_scratch");
  const proto::PpoSummary s = run_ppo_job(job(""), a);
  EXPECT_FALSE(s.fine_tuned());
  EXPECT_EQ(s.iterations(), 2);
  EXPECT_EQ(s.env_steps(), 1024);
  EXPECT_EQ(s.eval_start().episodes(), 2);
  EXPECT_EQ(s.eval_end().episodes(), 2);
  EXPECT_EQ(s.resolved().epochs(), 3);
  for (const char* f : {"summary.textproto", "spec.textproto", "metrics.jsonl", "ppo.safetensors"})
    EXPECT_TRUE(fs::exists(a.out_dir + "/" + f)) << f;
  PpoRunOptions b;
  b.out_dir = test::temp_dir("ppo_tuned");
  const proto::PpoSummary t = run_ppo_job(job(policy), b);
  EXPECT_TRUE(t.fine_tuned());
  EXPECT_GT(t.slots_loaded(), 2);
  EXPECT_NE(t.params_sha256(), s.params_sha256());
  EXPECT_NE(error_of([&] {
              ppo_config(parse_spec("ppo { " + training + " lr: -1 }"));
            }).find("lr must be positive"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              ppo_config(parse_spec("ppo { training { data { synthetic: \"rolling_noise\" } " +
                                    model + " } }"));
            }).find("dataset_dir is required"),
            std::string::npos);
  for (const auto& d : {ro.out_dir, a.out_dir, b.out_dir}) fs::remove_all(d);
}

// PPO from behaviour cloning's policy (method bc): its head already gives the action logits, so
// the fine-tune starts from exactly the BC policy (the same logits, bit for bit), with only the
// value head new; and a whole job loads a BC run's policy.safetensors.
TEST(Ppo, FineTunesABehaviourCloningPolicyFromItsOwnLogits) {
  methods::ModelConfig m = tiny_model();
  m.method = methods::Method::kBc;
  const LatentPolicy bc(m, 0, kActions);
  const std::vector<float> p = bc.store.init_params(11);
  Ppo ppo(m, kActions, tiny_config(1), bandits(), 1);
  EXPECT_EQ(ppo.load_by_name(bc.store, p), bc.store.params.count());
  EXPECT_LT(ppo.net().store.params.find("ppo.actor.w"), 0) << "no actor on a bc policy";
  nn::Tensor obs = nn::Tensor::empty({kActions, 3, kSize, kSize});
  for (int c = 0; c < kActions; ++c)
    ColourBandit::paint(c, obs.data() + static_cast<int64_t>(c) * 3 * kSize * kSize);
  nn::Graph g(bc.store, p.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
  const nn::Tensor want = g.value(bc(g, g.constant(obs), {}));
  const nn::Tensor got = ppo.logits(obs);
  ASSERT_EQ(got.size(), want.size());
  EXPECT_TRUE(std::equal(got.data(), got.data() + got.size(), want.data()));

  const std::string training =
      "training { data { dataset_dir: \"" + test::tiny_fish() +
      "\" } model { method: \"bc\" image_size: 16 impala_channels: [4, 8, 8] "
      "impala_features: 32 } batch_size: 16 micro_shards: 4 action_ratio: 1 distill { steps: 4 "
      "} decoder { episodes: 2 max_episode_steps: 10 } }";
  RunOptions ro;
  ro.out_dir = test::temp_dir("ppo_bc");
  (void)run_training_job(parse_spec("name: \"b\" " + training), ro);
  PpoRunOptions o;
  o.out_dir = test::temp_dir("ppo_from_bc");
  const proto::PpoSummary s = run_ppo_job(
      parse_spec("name: \"p\" ppo { " + training + " policy_checkpoint: \"" + ro.out_dir +
                 "/policy.safetensors\" env_steps: 512 envs: 16 horizon: 32 }"),
      o);
  EXPECT_TRUE(s.fine_tuned());
  EXPECT_EQ(s.slots_loaded(), bc.store.params.count()) << "encoder and head";
  for (const auto& d : {ro.out_dir, o.out_dir}) fs::remove_all(d);
}

// The service's resume point (jobs/ppo_job.h save / resume): a job saved after 3 of its 4
// iterations (an evaluation due) and resumed by a new PpoJobRun in the same directory ends
// with the whole run's parameters, evaluations and metrics.jsonl, bit for bit.
TEST(Ppo, AJobSavedAndResumedBetweenIterationsIsTheWholeRun) {
  const std::string training =
      "training { data { dataset_dir: \"" + test::tiny_fish() +
      "\" } model { method: \"lapo\" image_size: 16 impala_channels: [4, 8, 8] "
      "impala_features: 32 unet_base: 4 } micro_shards: 4 decoder { episodes: 18 "
      "max_episode_steps: 10 } }";
  const proto::JobSpec spec = parse_spec("name: \"r\" ppo { " + training +
                                         " env_steps: 2048 envs: 16 horizon: 32 "
                                         "max_episode_steps: 12 eval_every: 3 }");
  const std::string whole_dir = test::temp_dir("ppo_whole"),
                    parts_dir = test::temp_dir("ppo_parts");
  PpoJobRun whole(spec, whole_dir, 2, nullptr);
  whole.run_here();
  const proto::PpoSummary a = whole.finish();
  ASSERT_EQ(a.iterations(), 4);
  {
    PpoJobRun first(spec, parts_dir, 1, nullptr);
    while (first.ppo().iterations_done() < 3 || !first.evaluation_due()) {
      if (first.evaluation_due()) {
        std::vector<RolloutGroupResult> g;
        for (int k = 0; k < first.eval_groups(); ++k)
          g.push_back(
              ppo_eval_group(first.context(), first.ppo().model(), first.ppo().params().data(), k));
        first.record_evaluation(g);
      } else {
        first.record_iteration(first.ppo().iterate());
      }
    }
    first.save(parts_dir + "/ppo-3");
    // What it logs after the save (the evaluation due) is cut off again by the resume.
    std::vector<RolloutGroupResult> g;
    for (int k = 0; k < first.eval_groups(); ++k)
      g.push_back(
          ppo_eval_group(first.context(), first.ppo().model(), first.ppo().params().data(), k));
    first.record_evaluation(g);
  }
  PpoJobRun second(spec, parts_dir, 2, nullptr);
  second.resume(parts_dir + "/ppo-3");
  EXPECT_EQ(second.ppo().iterations_done(), 3);
  EXPECT_TRUE(second.evaluation_due());
  second.run_here();
  const proto::PpoSummary b = second.finish();
  EXPECT_EQ(b.params_sha256(), a.params_sha256());
  EXPECT_EQ(b.eval_start().mean_return(), a.eval_start().mean_return());
  EXPECT_EQ(b.eval_end().mean_return(), a.eval_end().mean_return());
  EXPECT_EQ(b.train_return_last(), a.train_return_last());
  EXPECT_EQ(b.fine_tuned(), a.fine_tuned());
  EXPECT_EQ(io::read_file(parts_dir + "/metrics.jsonl"),
            io::read_file(whole_dir + "/metrics.jsonl"));
  // A state that is not this job's is refused, naming the file.
  const proto::JobSpec other =
      parse_spec("name: \"r\" ppo { " + training + " env_steps: 2048 envs: 32 horizon: 16 }");
  PpoJobRun third(other, test::temp_dir("ppo_other"), 1, nullptr);
  EXPECT_NE(error_of([&] { third.resume(parts_dir + "/ppo-3"); }).find("environment copies"),
            std::string::npos);
  EXPECT_NE(error_of([&] { third.resume(parts_dir + "/nothing"); }).find("nothing"),
            std::string::npos);
  for (const auto& d : {whole_dir, parts_dir}) fs::remove_all(d);
}

}  // namespace
}  // namespace laof::jobs
