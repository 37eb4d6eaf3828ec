// Finite-difference checks of the blocks (directional mode: random directions over all
// parameters and inputs, robust to the odd ReLU kink inside a block), plus the latent heads.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "common/gradcheck.h"
#include "nn/blocks/impala.h"
#include "nn/blocks/mlp.h"
#include "nn/blocks/unet.h"
#include "nn/latent/gaussian.h"
#include "nn/latent/vq_ema.h"
#include "nn/modules.h"
#include "nn/ops/elementwise.h"

namespace laof::nn {
namespace {
using testing::grad_check;
using testing::GradCheckOptions;
using testing::random_tensor;

GradCheckOptions directional() {
  GradCheckOptions o;
  o.directions = 6;
  // Unit directions: each value moves by ~eps/sqrt(n). At 1e-3 the tiny nets here still cross
  // the odd ReLU kink or pooling near-tie (numeric off by ~5%, converging to the analytic value
  // as eps shrinks); at 1e-4 float rounding of the objective starts to show. 3e-4 sits between.
  o.eps = 3e-4f;
  o.rtol = 1e-2f;
  o.atol = 1e-3f;
  return o;
}

// The shared check (common/gradcheck.h), directional by default here.
int check_block(ParamStore& store, std::vector<Tensor> inputs, const testing::GraphFn& f,
                const std::string& what, GradCheckOptions opt = directional()) {
  return testing::check_module(store, std::move(inputs), f, what, opt);
}

TEST(BlockGrad, LinearAndConvModulesElementwise) {
  ParamStore s;
  Linear lin(s, "lin", 5, 3);
  Conv2d conv(s, "conv", 2, 3, 3, 1, 1);
  ConvTranspose2x2 up(s, "up", 3, 2);
  LayerNorm ln(s, "ln", 3);
  GradCheckOptions o;  // elementwise: these are smooth
  EXPECT_EQ(0, check_block(
                   s, {random_tensor({2, 5}, 1), random_tensor({2, 2, 4, 4}, 2)},
                   [&](Graph& g, const std::vector<Var>& v) {
                     Var a = ln(g, lin(g, v[0]));
                     Var b = up(g, conv(g, v[1]));
                     return add(g, mean_all(g, a), mean_all(g, b));
                   },
                   "modules", o));
}

TEST(BlockGrad, BatchNormModuleWritesStatsAndUpdatesRunning) {
  ParamStore s;
  BatchNorm2d bn(s, "bn", 2);
  std::vector<float> params = s.init_params(1), buffers = s.init_buffers(1);
  std::vector<float> stats(static_cast<size_t>(s.stats.total()), 0.f);
  Graph g(s, params.data(), nullptr, buffers.data(), stats.data(), Mode::kTrain);
  // Channel 0 holds {1,2,3,4}, channel 1 holds {0,0,0,8}: means 2.5 / 2, unbiased vars 5/3, 16.
  Tensor x = Tensor::from({2, 2, 1, 2}, {1, 2, 0, 0, 3, 4, 0, 8});
  bn(g, g.constant(x));
  EXPECT_FLOAT_EQ(stats[0], 2.5f);
  EXPECT_FLOAT_EQ(stats[1], 2.f);
  EXPECT_NEAR(stats[2], 5.f / 3.f, 1e-6f);
  EXPECT_NEAR(stats[3], 16.f, 1e-5f);
  s.apply_stats(stats.data(), 1, buffers.data());
  const int64_t rm = s.buffers.slot(bn.running_mean).offset,
                rv = s.buffers.slot(bn.running_var).offset;
  EXPECT_NEAR(buffers[static_cast<size_t>(rm)], 0.25f, 1e-6f);
  EXPECT_NEAR(buffers[static_cast<size_t>(rv + 1)], 0.9f + 1.6f, 1e-5f);
}

TEST(BlockGrad, Impala) {
  ParamStore s;
  ImpalaEncoder enc(s, "impala", 3, {4, 5}, 7, 6, 8);
  EXPECT_EQ(0, check_block(
                   s, {random_tensor({2, 3, 7, 6}, 5)},
                   [&](Graph& g, const std::vector<Var>& v) { return enc(g, v[0]); }, "impala"));
}

TEST(BlockGrad, ImpalaShapes) {
  ParamStore s;
  ImpalaEncoder enc(s, "idm", 6, {16, 32, 32}, 64, 64, 256);
  std::vector<float> params = s.init_params(1), buffers = s.init_buffers(1);
  Graph g(s, params.data(), nullptr, buffers.data(), nullptr, Mode::kEval);
  EXPECT_EQ(g.value(enc(g, g.constant(Tensor::zeros({1, 6, 64, 64})))).shape(), (Shape{1, 256}));
  EXPECT_EQ(s.params.slot(enc.fc.w).shape, (Shape{256, 32 * 8 * 8}));
}

TEST(BlockGrad, UnetDownUp) {
  ParamStore s;
  DownBlock down(s, "down", 3, 4);
  UpBlock up(s, "up", 4, 3);
  EXPECT_EQ(
      0, check_block(
             s, {random_tensor({2, 3, 4, 4}, 6)},
             [&](Graph& g, const std::vector<Var>& v) { return up(g, down(g, v[0])); }, "down/up"));
}

TEST(BlockGrad, UnetWithImageAndLatent) {
  ParamStore s;
  UNet net(s, "fdm", 3, 6, 4, 8);
  EXPECT_EQ(0,
            check_block(
                s, {random_tensor({3, 3, 8, 8}, 7), random_tensor({3, 6}, 8)},
                [&](Graph& g, const std::vector<Var>& v) { return net(g, v[0], v[1]); }, "unet"));
}

// In eval mode (batch norm with its running statistics). Its only input is the latent
// broadcast over the image, so in train mode most channels of a 3-sample batch have a
// per-channel variance near zero and batch norm amplifies them by up to 1/sqrt(eps): float32
// finite differences then disagree with the analytic gradient by 5-25 % at every eps from 3e-3
// to 3e-5 on some initialisations (they agree in eval mode at 3e-4 and 1e-3 on every seed
// tried). Batch norm's train-mode gradient is checked in BatchNormModuleWritesStats... and,
// inside a U-Net, in UnetWithImageAndLatent.
TEST(BlockGrad, UnetLatentOnly) {
  ParamStore s;
  UNet net(s, "flow", 0, 6, 4, 8);
  GradCheckOptions o = directional();
  o.mode = Mode::kEval;
  EXPECT_EQ(0, check_block(
                   s, {random_tensor({3, 6}, 9)},
                   [&](Graph& g, const std::vector<Var>& v) { return net(g, Var{}, v[0]); },
                   "unet latent only", o));
}

TEST(BlockGrad, UnetPaperShapes) {
  ParamStore s;
  UNet net(s, "fdm", 3, 128, 24, 64);
  EXPECT_EQ(net.down.size(), 5u);
  EXPECT_EQ(net.up.size(), 6u);
  EXPECT_EQ(s.params.slot(net.bottleneck.w).shape, (Shape{768, 384, 2, 2}));
  EXPECT_EQ(s.params.slot(net.up[0].conv.w).shape, (Shape{768 + 128, 384, 2, 2}));
  EXPECT_EQ(s.params.slot(net.down[0].conv.w).shape, (Shape{24, 131, 3, 3}));
  EXPECT_EQ(s.params.slot(net.final_conv.w).shape, (Shape{24, 27, 3, 3}));
  std::vector<float> params = s.init_params(1), buffers = s.init_buffers(1);
  Graph g(s, params.data(), nullptr, buffers.data(), nullptr, Mode::kEval);
  const Tensor& y = g.value(
      net(g, g.constant(Tensor::zeros({1, 3, 64, 64})), g.constant(Tensor::zeros({1, 128}))));
  EXPECT_EQ(y.shape(), (Shape{1, 3, 64, 64}));
}

TEST(BlockGrad, MlpAndGaussianHead) {
  ParamStore s;
  Mlp mlp(s, "mlp", {5, 7, 4});
  GaussianHead head(s, "head", 4, 3);
  const Tensor noise = random_tensor({2, 3}, 10, -1.f, 1.f);
  EXPECT_EQ(0, check_block(
                   s, {random_tensor({2, 5}, 11)},
                   [&](Graph& g, const std::vector<Var>& v) {
                     GaussianOutput o = head(g, mlp(g, v[0]), noise);
                     return add(g, mean_all(g, o.z), scale(g, o.kl, 0.1f));
                   },
                   "mlp+gaussian"));
}

TEST(VqEma, StraightThroughAndCommitmentGradients) {
  ParamStore s;
  VqConfig cfg;
  cfg.num_codebooks = 2;
  cfg.num_codes = 5;
  cfg.code_dim = 3;
  cfg.num_slots = 2;
  VectorQuantizerEMA vq(s, "vq", cfg);
  std::vector<float> params = s.init_params(1), buffers = s.init_buffers(1);
  std::vector<float> grads(params.size());
  Graph g(s, params.data(), grads.data(), buffers.data(), nullptr, Mode::kTrain);
  Tensor zt = random_tensor({3, 12}, 12, -0.2f, 0.2f);
  Var z = g.leaf(zt);
  VqOutput o = vq(g, z);
  // Straight-through: the gradient of sum(R * quantized) w.r.t. z is exactly R.
  const Tensor r = random_tensor({3, 12}, 13);
  g.backward(o.quantized, r);
  for (int64_t i = 0; i < r.size(); ++i) EXPECT_EQ(g.grad(z)[i], r[i]);
  // Commitment loss: FD with the codes fixed (eps far below the distance to a code switch).
  testing::GradCheckCase c{&s, &params, &buffers, {zt}};
  GradCheckOptions opt;
  opt.eps = 1e-3f;
  opt.check_params = false;
  EXPECT_EQ(0, grad_check(
                   c, [&](Graph& gg, const std::vector<Var>& v) { return vq(gg, v[0]).loss; }, opt,
                   "vq commitment"));
}

TEST(VqEma, NearestCodeAndEmaUpdateByHand) {
  ParamStore s;
  VqConfig cfg;
  cfg.num_codebooks = 1;
  cfg.num_codes = 2;
  cfg.code_dim = 1;
  cfg.num_slots = 1;
  cfg.decay = 0.5f;
  cfg.eps = 0.f;
  cfg.commitment = 0.25f;
  VectorQuantizerEMA vq(s, "vq", cfg);
  std::vector<float> params, buffers = s.init_buffers(1);
  const int64_t e = s.buffers.slot(vq.embedding).offset, w = s.buffers.slot(vq.ema_weight).offset;
  const int64_t c = s.buffers.slot(vq.ema_count).offset;
  buffers[static_cast<size_t>(e)] = -1.f;
  buffers[static_cast<size_t>(e + 1)] = 1.f;
  buffers[static_cast<size_t>(w)] = -1.f;
  buffers[static_cast<size_t>(w + 1)] = 1.f;
  std::vector<float> stats(static_cast<size_t>(s.stats.total()), 0.f);
  Graph g(s, params.data(), nullptr, buffers.data(), stats.data(), Mode::kTrain);
  VqOutput o = vq(g, g.constant(Tensor::from({3, 1}, {-0.5f, 0.75f, 2.f})));
  EXPECT_EQ(o.indices, (std::vector<int>{0, 1, 1}));
  const Tensor& q = g.value(o.quantized);
  EXPECT_EQ(q[0], -1.f);
  EXPECT_EQ(q[1], 1.f);
  // loss = 0.25 * mean(0.25, 0.0625, 1) = 0.25 * 1.3125 / 3
  EXPECT_NEAR(g.value(o.loss)[0], 0.25f * 1.3125f / 3.f, 1e-7f);
  // Perplexity of usage (1/3, 2/3).
  const double h = -(1.0 / 3 * std::log(1.0 / 3) + 2.0 / 3 * std::log(2.0 / 3));
  EXPECT_NEAR(o.perplexity, std::exp(h), 1e-5);
  s.apply_stats(stats.data(), 1, buffers.data());
  // counts: c = 0.5*0 + 0.5*(1,2) = (0.5, 1); eps = 0 leaves them. weights: 0.5*(-1,1) +
  // 0.5*(-0.5, 2.75) = (-0.75, 1.875); embedding = w / c = (-1.5, 1.875).
  EXPECT_NEAR(buffers[static_cast<size_t>(c)], 0.5f, 1e-7f);
  EXPECT_NEAR(buffers[static_cast<size_t>(c + 1)], 1.f, 1e-7f);
  EXPECT_NEAR(buffers[static_cast<size_t>(e)], -1.5f, 1e-6f);
  EXPECT_NEAR(buffers[static_cast<size_t>(e + 1)], 1.875f, 1e-6f);
}

// Four well-separated clusters far from the codebook's small initial codes: every vector is
// nearest to the same code, which EMA then drags to the overall mean, so without restarts one
// code serves all four clusters forever (the collapse the benchmark found). With dead-code
// restarts the busiest code is split until each cluster has a code of its own.
int codes_used_after_training(float restart) {
  ParamStore s;
  VqConfig cfg;
  cfg.num_codebooks = 1;
  cfg.num_codes = 16;
  cfg.code_dim = 4;
  cfg.num_slots = 1;
  cfg.decay = 0.9f;
  cfg.restart = restart;
  VectorQuantizerEMA vq(s, "vq", cfg);
  std::vector<float> params, buffers = s.init_buffers(1);
  auto cluster_point = [](int k, float jitter) {
    std::vector<float> v(4, 10.f);  // far from U(-5/16, 5/16) codes, all in one direction
    v[static_cast<size_t>(k)] += 4.f;
    for (float& x : v) x += jitter;
    return v;
  };
  nn::CounterRng rng(9, {1});
  for (int step = 0; step < 200; ++step) {
    std::vector<float> z;
    for (int i = 0; i < 64; ++i) {
      const std::vector<float> v = cluster_point(i % 4, 0.3f * rng.normal());
      z.insert(z.end(), v.begin(), v.end());
    }
    std::vector<float> stats(static_cast<size_t>(s.stats.total()), 0.f);
    Graph g(s, params.data(), nullptr, buffers.data(), stats.data(), Mode::kTrain);
    vq(g, g.constant(Tensor::from({64, 4}, z)));
    s.apply_stats(stats.data(), 1, buffers.data());
  }
  std::vector<float> centres;
  for (int k = 0; k < 4; ++k) {
    const std::vector<float> v = cluster_point(k, 0.f);
    centres.insert(centres.end(), v.begin(), v.end());
  }
  const std::vector<int> idx = vq.assign(buffers.data(), centres.data(), 4, s);
  return static_cast<int>(std::set<int>(idx.begin(), idx.end()).size());
}

TEST(VqEma, CollapsedCodebookStaysCollapsedWithoutRestarts) {
  EXPECT_EQ(codes_used_after_training(0.f), 1);
}

TEST(VqEma, DeadCodeRestartsGiveEveryClusterItsOwnCode) {
  EXPECT_EQ(codes_used_after_training(0.1f), 4);
}

TEST(VqEma, RestartIsOffByDefaultAndKeepsTheLayout) {
  ParamStore a, b;
  VqConfig cfg;
  VectorQuantizerEMA off(a, "vq", cfg);
  cfg.restart = 0.1f;
  VectorQuantizerEMA on(b, "vq", cfg);
  EXPECT_EQ(off.steps, -1);
  EXPECT_EQ(a.buffers.find("vq.steps"), -1) << "older checkpoints must load";
  EXPECT_GE(b.buffers.find("vq.steps"), 0);
  cfg.restart = 1.f;
  ParamStore c;
  EXPECT_THROW(VectorQuantizerEMA(c, "vq", cfg), std::invalid_argument);
}

}  // namespace
}  // namespace laof::nn
