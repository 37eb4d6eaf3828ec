// Training-level checks: tiny networks learn known functions; micro-shard gradients are bitwise
// independent of the thread count; checkpoints round-trip bit for bit and resume exactly.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "common/tiny_model.h"
#include "methods/synthetic.h"
#include "methods/trainer.h"
#include "nn/blocks/mlp.h"
#include "nn/checkpoint.h"
#include "nn/ops/loss.h"
#include "nn/rng.h"

namespace laof {
namespace {
using nn::Graph;
using nn::Tensor;
using nn::Var;

// Fits y = 2 x0 - 3 x1 + 0.5 x2 + 1 with a Linear layer: the optimum is known exactly.
TEST(Training, LinearRegressionFindsTheKnownWeights) {
  nn::ParamStore s;
  nn::Linear lin(s, "lin", 3, 1);
  std::vector<float> p = s.init_params(1), buf;
  nn::AdamW opt(s.params.total(), nn::AdamWConfig{0.9f, 0.999f, 1e-8f, 0.f});
  nn::CounterRng rng(5, {1});
  Tensor x = Tensor::empty({64, 3}), y = Tensor::empty({64, 1});
  for (int i = 0; i < 64; ++i) {
    for (int j = 0; j < 3; ++j) x[i * 3 + j] = 2.f * rng.uniform() - 1.f;
    y[i] = 2.f * x[i * 3] - 3.f * x[i * 3 + 1] + 0.5f * x[i * 3 + 2] + 1.f;
  }
  for (int it = 0; it < 1500; ++it) {
    std::vector<float> g(p.size(), 0.f);
    Graph gr(s, p.data(), g.data(), buf.data(), nullptr, nn::Mode::kTrain);
    gr.backward(nn::mse_loss(gr, lin(gr, gr.constant(x)), gr.constant(y)));
    opt.step(p.data(), g.data(), it < 1000 ? 1e-2f : 1e-3f);
  }
  const int64_t w = s.params.slot(lin.w).offset, b = s.params.slot(lin.b).offset;
  EXPECT_NEAR(p[static_cast<size_t>(w)], 2.f, 1e-2f);
  EXPECT_NEAR(p[static_cast<size_t>(w + 1)], -3.f, 1e-2f);
  EXPECT_NEAR(p[static_cast<size_t>(w + 2)], 0.5f, 1e-2f);
  EXPECT_NEAR(p[static_cast<size_t>(b)], 1.f, 1e-2f);
}

// An MLP learns a nonlinear function (and a classifier separates two classes).
TEST(Training, MlpLearnsANonlinearFunction) {
  nn::ParamStore s;
  nn::Mlp mlp(s, "mlp", {2, 32, 32, 1});
  std::vector<float> p = s.init_params(2), buf;
  nn::AdamW opt(s.params.total(), nn::AdamWConfig{});
  nn::CounterRng rng(6, {1});
  const int n = 128;
  Tensor x = Tensor::empty({n, 2}), y = Tensor::empty({n, 1});
  for (int i = 0; i < n; ++i) {
    x[2 * i] = 2.f * rng.uniform() - 1.f;
    x[2 * i + 1] = 2.f * rng.uniform() - 1.f;
    y[i] = std::sin(3.f * x[2 * i]) * 0.5f + x[2 * i + 1] * x[2 * i + 1];
  }
  float first = 0.f, last = 0.f;
  for (int it = 0; it < 1500; ++it) {
    std::vector<float> g(p.size(), 0.f);
    Graph gr(s, p.data(), g.data(), buf.data(), nullptr, nn::Mode::kTrain);
    Var l = nn::mse_loss(gr, mlp(gr, gr.constant(x)), gr.constant(y));
    if (it == 0) first = gr.value(l)[0];
    last = gr.value(l)[0];
    gr.backward(l);
    opt.step(p.data(), g.data(), 3e-3f);
  }
  EXPECT_GT(first, 0.05f);
  EXPECT_LT(last, 3e-3f) << "first loss " << first;
}

methods::BatchSource random_frames(int size, uint64_t seed) {
  return [size, seed](int64_t step, int shard, int n) {
    nn::CounterRng rng(seed, {static_cast<uint64_t>(step), static_cast<uint64_t>(shard)});
    methods::Batch b;
    for (Tensor* t : {&b.obs_t, &b.obs_t1, &b.flow}) {
      *t = Tensor::empty({n, 3, size, size});
      for (int64_t i = 0; i < t->size(); ++i) (*t)[i] = rng.uniform() - 0.5f;
    }
    return b;
  };
}

methods::ModelConfig tiny_laof() {
  return testutil::tiny_model();
}

methods::TrainConfig tiny_train(int threads) {
  methods::TrainConfig t;
  t.batch_size = 8;
  t.micro_shards = 4;
  t.threads = threads;
  t.seed = 3;
  t.schedule.total_steps = 100;
  return t;
}

// The transformer backbone of the paper's LIBERO half (issue 18) on the same tiny LAOF.
methods::ModelConfig tiny_st_laof() {
  methods::ModelConfig c = tiny_laof();
  c.backbone = methods::Backbone::kStTransformer;
  c.transformer = methods::TransformerShape{4, 16, 2, 1, 32};
  c.vq.restart = 0.1f;  // the jobs' default (model.vq_restart)
  return c;
}

void expect_bitwise_independent_of_threads(const methods::ModelConfig& config) {
  methods::LatentActionModel model(config);
  std::vector<std::vector<float>> finals, bufs;
  std::vector<float> losses;
  for (int threads : {1, 2, 4}) {
    methods::Trainer tr(model, tiny_train(threads), random_frames(16, 9));
    methods::StepMetrics m;
    for (int i = 0; i < 3; ++i) m = tr.step();
    finals.push_back(tr.params());
    bufs.push_back(tr.buffers());
    losses.push_back(m.loss);
  }
  for (size_t i = 1; i < finals.size(); ++i) {
    ASSERT_EQ(finals[i].size(), finals[0].size());
    EXPECT_EQ(0, std::memcmp(finals[i].data(), finals[0].data(), finals[0].size() * sizeof(float)))
        << "parameters differ between 1 and " << (i == 1 ? 2 : 4) << " threads";
    EXPECT_EQ(0, std::memcmp(bufs[i].data(), bufs[0].data(), bufs[0].size() * sizeof(float)));
    EXPECT_EQ(losses[i], losses[0]);
  }
}

TEST(Training, ShardedStepsAreBitwiseIndependentOfThreads) {
  expect_bitwise_independent_of_threads(tiny_laof());
}

TEST(Training, TransformerStepsAreBitwiseIndependentOfThreads) {
  expect_bitwise_independent_of_threads(tiny_st_laof());
}

// Known dynamics: o_t+1 is o_t rolled one pixel in the direction of a hidden action, and the
// flow target is a constant colour per action. The action is recoverable from (o_t, o_t+1), so
// a working IDM -> latent -> flow decoder drives the flow loss far below its starting value.
void expect_laof_learns_a_known_dynamics(const methods::ModelConfig& mc, int steps, float lr) {
  methods::LatentActionModel model(mc);
  const int S = 16;
  auto source = methods::rolling_noise(S, 21);
  methods::TrainConfig cfg = tiny_train(2);
  cfg.batch_size = 16;
  cfg.schedule = nn::LrSchedule{lr, 10, steps + 100, 0.1f, 0.1f};
  methods::Trainer tr(model, cfg, source);
  // A decoder that ignores the latent can at best predict each channel's mean colour over the
  // four actions: MSE = mean over channels of the variance = (0.11 + 0.11 + 0.08) / 3 = 0.1.
  const float no_information = methods::kRollingNoiseNoInformationMse;
  const float first = tr.step().flow;
  float last = first;
  for (int i = 0; i < steps; ++i) last = tr.step().flow;
  std::printf("flow loss %.4f -> %.4f (no-information level %.2f)\n", first, last, no_information);
  EXPECT_GT(first, no_information);
  EXPECT_LT(last, 0.6f * no_information) << "flow loss " << first << " -> " << last;
}

TEST(Training, LaofLearnsAKnownDynamics) {
  expect_laof_learns_a_known_dynamics(tiny_laof(), 300, 2e-3f);
}

// The same with the transformer IDM and flow decoder. Without the dead-code restarts
// (vq.restart 0) it stays at the no-information level: 0.099 after these 600 steps.
TEST(Training, TransformerLaofLearnsAKnownDynamics) {
  expect_laof_learns_a_known_dynamics(tiny_st_laof(), 600, 1e-3f);
}

TEST(Checkpoint, RoundTripIsBitwiseAndResumesExactly) {
  methods::LatentActionModel model(tiny_laof());
  const auto dir =
      std::filesystem::temp_directory_path() / ("laof_ckpt_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "a.safetensors").string();
  methods::Trainer a(model, tiny_train(2), random_frames(16, 5));
  a.step();
  a.step();
  nn::TrainingState st;
  st.model = "tiny laof";
  st.params = a.params();
  st.buffers = a.buffers();
  st.has_optimizer = true;
  st.optimizer = a.optimizer();
  st.step = a.steps_done();
  st.rng = nn::CounterRng(77, {1, 2}).state();
  nn::save_checkpoint(path, model.store(), st);
  const nn::TrainingState back = nn::load_checkpoint(path, model.store());
  EXPECT_EQ(back.params, st.params);
  EXPECT_EQ(0, std::memcmp(back.params.data(), st.params.data(), st.params.size() * 4));
  EXPECT_EQ(0, std::memcmp(back.buffers.data(), st.buffers.data(), st.buffers.size() * 4));
  EXPECT_EQ(0,
            std::memcmp(back.optimizer.m().data(), st.optimizer.m().data(), st.params.size() * 4));
  EXPECT_EQ(0,
            std::memcmp(back.optimizer.v().data(), st.optimizer.v().data(), st.params.size() * 4));
  EXPECT_EQ(back.optimizer.steps(), 2);
  EXPECT_EQ(back.step, 2);
  EXPECT_EQ(back.rng, st.rng);
  EXPECT_EQ(back.model, "tiny laof");
  // Resume: a fresh trainer loaded from the checkpoint takes the same next step as `a`.
  methods::Trainer b(model, tiny_train(1), random_frames(16, 5));
  b.params() = back.params;
  b.buffers() = back.buffers;
  b.optimizer() = back.optimizer;
  b.set_steps_done(back.step);
  a.step();
  b.step();
  EXPECT_EQ(0, std::memcmp(a.params().data(), b.params().data(), a.params().size() * 4));
  // Another model's store must be refused with the file named.
  methods::ModelConfig other = tiny_laof();
  other.method = methods::Method::kLapo;
  methods::LatentActionModel lapo(other);
  try {
    nn::load_checkpoint(path, lapo.store());
    ADD_FAILURE() << "loading a LAOF checkpoint into a LAPO model succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("a.safetensors"), std::string::npos) << e.what();
  }
  // A truncated file is refused with the file named.
  const auto size = std::filesystem::file_size(path);
  std::filesystem::resize_file(path, size / 2);
  try {
    nn::load_checkpoint(path, model.store());
    ADD_FAILURE() << "a truncated checkpoint loaded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("a.safetensors"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace laof
