// Finite-difference checks of every differentiable op (elementwise mode, kink-free inputs).
#include <gtest/gtest.h>

#include <cmath>

#include "common/gradcheck.h"
#include "nn/latent/gaussian.h"
#include "nn/latent/vq_ema.h"
#include "nn/ops/conv.h"
#include "nn/ops/elementwise.h"
#include "nn/ops/linear.h"
#include "nn/ops/loss.h"
#include "nn/ops/norm.h"
#include "nn/ops/pool.h"
#include "nn/ops/ppo.h"

namespace laof::nn {
namespace {
using testing::away_from_zero;
using testing::grad_check;
using testing::GradCheckOptions;
using testing::random_tensor;

using testing::check_op;

TEST(OpGrad, Linear) {
  EXPECT_EQ(0, check_op(
                   {random_tensor({3, 5}, 1), random_tensor({4, 5}, 2), random_tensor({4}, 3)},
                   [](Graph& g, const std::vector<Var>& v) { return linear(g, v[0], v[1], v[2]); },
                   "linear"));
}

struct ConvCase {
  int n, c, h, w, o, k, s, p;
};

TEST(OpGrad, Conv2d) {
  for (ConvCase cc : {ConvCase{2, 3, 6, 6, 4, 3, 1, 1}, ConvCase{1, 2, 7, 5, 3, 3, 2, 1},
                      ConvCase{2, 4, 4, 4, 5, 2, 1, 0}, ConvCase{1, 5, 3, 4, 2, 1, 1, 0}}) {
    const std::string what = "conv2d k" + std::to_string(cc.k) + " s" + std::to_string(cc.s) +
                             " p" + std::to_string(cc.p);
    EXPECT_EQ(0, check_op(
                     {random_tensor({cc.n, cc.c, cc.h, cc.w}, 4),
                      random_tensor({cc.o, cc.c, cc.k, cc.k}, 5), random_tensor({cc.o}, 6)},
                     [cc](Graph& g, const std::vector<Var>& v) {
                       return conv2d(g, v[0], v[1], v[2], cc.s, cc.p);
                     },
                     what));
  }
}

TEST(OpGrad, ConvTranspose2x2) {
  EXPECT_EQ(0, check_op(
                   {random_tensor({2, 3, 3, 4}, 7), random_tensor({3, 5, 2, 2}, 8),
                    random_tensor({5}, 9)},
                   [](Graph& g, const std::vector<Var>& v) {
                     return conv_transpose2x2(g, v[0], v[1], v[2]);
                   },
                   "conv_transpose2x2"));
}

TEST(OpGrad, Conv2dBroadcast) {
  EXPECT_EQ(0, check_op(
                   {random_tensor({2, 3, 5, 6}, 10), random_tensor({2, 4}, 11),
                    random_tensor({3, 7, 3, 3}, 12), random_tensor({3}, 13)},
                   [](Graph& g, const std::vector<Var>& v) {
                     return conv2d_broadcast(g, v[0], v[1], v[2], v[3], 5, 6, 1, 1);
                   },
                   "conv2d_broadcast"));
  EXPECT_EQ(
      0, check_op(
             {random_tensor({2, 4}, 14), random_tensor({3, 4, 3, 3}, 15), random_tensor({3}, 16)},
             [](Graph& g, const std::vector<Var>& v) {
               return conv2d_broadcast(g, Var{}, v[0], v[1], v[2], 4, 4, 1, 1);
             },
             "conv2d_broadcast latent only"));
}

TEST(OpGrad, Conv2dBroadcastEqualsMaterialisedConcat) {
  ParamStore store;
  std::vector<float> none;
  Graph g(store, none.data(), nullptr, none.data(), nullptr, Mode::kEval);
  Var x = g.constant(random_tensor({2, 3, 6, 6}, 20));
  Var z = g.constant(random_tensor({2, 5}, 21));
  Var w = g.constant(random_tensor({4, 8, 3, 3}, 22));
  Var b = g.constant(random_tensor({4}, 23));
  const Tensor& fused = g.value(conv2d_broadcast(g, x, z, w, b, 6, 6, 1, 1));
  const Tensor& plain =
      g.value(conv2d(g, concat_channels(g, {x, broadcast_hw(g, z, 6, 6)}), w, b, 1, 1));
  ASSERT_EQ(fused.shape(), plain.shape());
  for (int64_t i = 0; i < fused.size(); ++i) EXPECT_NEAR(fused[i], plain[i], 1e-5f) << i;
}

// Inputs with all values distinct and spaced well beyond eps, so the argmax never flips.
Tensor distinct_values(Shape s, uint64_t seed) {
  Tensor t = Tensor::empty(std::move(s));
  std::vector<int64_t> perm(static_cast<size_t>(t.size()));
  for (size_t i = 0; i < perm.size(); ++i) perm[i] = static_cast<int64_t>(i);
  CounterRng rng(seed, {3});
  for (size_t i = perm.size(); i > 1; --i) std::swap(perm[i - 1], perm[rng.uniform_index(i)]);
  for (int64_t i = 0; i < t.size(); ++i)
    t[i] = -2.f + 0.05f * static_cast<float>(perm[static_cast<size_t>(i)]);
  return t;
}

TEST(OpGrad, MaxPool) {
  EXPECT_EQ(0, check_op(
                   {distinct_values({2, 2, 7, 6}, 30)},
                   [](Graph& g, const std::vector<Var>& v) { return max_pool2d(g, v[0], 3, 2, 1); },
                   "maxpool 3x3 s2 p1"));
  EXPECT_EQ(0, check_op(
                   {distinct_values({1, 3, 6, 8}, 31)},
                   [](Graph& g, const std::vector<Var>& v) { return max_pool2d(g, v[0], 2, 2, 0); },
                   "maxpool 2x2"));
}

TEST(OpGrad, MaxPoolShapesAndValues) {
  ParamStore store;
  std::vector<float> none;
  Graph g(store, none.data(), nullptr, none.data(), nullptr, Mode::kEval);
  Tensor x = Tensor::from({1, 1, 4, 4}, {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16});
  const Tensor& y = g.value(max_pool2d(g, g.constant(x), 3, 2, 1));
  EXPECT_EQ(y.shape(), (Shape{1, 1, 2, 2}));
  EXPECT_EQ(y[0], 6.f);
  EXPECT_EQ(y[1], 8.f);
  EXPECT_EQ(y[2], 14.f);
  EXPECT_EQ(y[3], 16.f);
  const Tensor& y2 = g.value(max_pool2d(g, g.constant(x), 2, 2, 0));
  EXPECT_EQ(y2[0], 6.f);
  EXPECT_EQ(y2[3], 16.f);
}

TEST(OpGrad, BatchNormTrainAndEval) {
  GradCheckOptions opt;
  opt.rtol = 2e-2f;
  EXPECT_EQ(0, check_op(
                   {random_tensor({3, 4, 3, 3}, 40), random_tensor({4}, 41, 0.5f, 1.5f),
                    random_tensor({4}, 42)},
                   [](Graph& g, const std::vector<Var>& v) {
                     return batch_norm2d(g, v[0], v[1], v[2], nullptr, nullptr, nullptr, 1e-5f);
                   },
                   "batchnorm train", opt));
  static const float rm[4] = {0.1f, -0.2f, 0.3f, 0.f}, rv[4] = {1.5f, 0.7f, 1.f, 2.f};
  opt.mode = Mode::kEval;
  EXPECT_EQ(0,
            check_op(
                {random_tensor({2, 4, 3, 3}, 43), random_tensor({4}, 44), random_tensor({4}, 45)},
                [](Graph& g, const std::vector<Var>& v) {
                  return batch_norm2d(g, v[0], v[1], v[2], rm, rv, nullptr, 1e-5f);
                },
                "batchnorm eval", opt));
}

TEST(OpGrad, LayerNorm) {
  EXPECT_EQ(0, check_op(
                   {random_tensor({3, 6}, 50), random_tensor({6}, 51), random_tensor({6}, 52)},
                   [](Graph& g, const std::vector<Var>& v) {
                     return layer_norm(g, v[0], v[1], v[2], 1e-5f);
                   },
                   "layernorm"));
}

TEST(OpGrad, Elementwise) {
  EXPECT_EQ(0, check_op(
                   {away_from_zero({2, 3, 4}, 60)},
                   [](Graph& g, const std::vector<Var>& v) { return relu(g, v[0]); }, "relu"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({2, 7}, 61, -2.f, 2.f)},
                   [](Graph& g, const std::vector<Var>& v) { return tanh_op(g, v[0]); }, "tanh"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({5}, 62)},
                   [](Graph& g, const std::vector<Var>& v) { return scale(g, v[0], -1.5f, 0.3f); },
                   "scale"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({2, 3}, 63), random_tensor({2, 3}, 64)},
                   [](Graph& g, const std::vector<Var>& v) {
                     return sub(g, add(g, v[0], v[1]), scale(g, v[1], 2.f));
                   },
                   "add/sub"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({2, 2, 3, 3}, 65), random_tensor({2, 3, 3, 3}, 66)},
                   [](Graph& g, const std::vector<Var>& v) {
                     return concat_channels(g, {v[0], v[1]});
                   },
                   "concat"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({2, 3}, 67)},
                   [](Graph& g, const std::vector<Var>& v) { return broadcast_hw(g, v[0], 3, 2); },
                   "broadcast_hw"));
  EXPECT_EQ(0,
            check_op(
                {random_tensor({2, 3, 2, 2}, 68)},
                [](Graph& g, const std::vector<Var>& v) { return flatten(g, v[0]); }, "flatten"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({3, 4}, 69)},
                   [](Graph& g, const std::vector<Var>& v) { return mean_all(g, v[0]); }, "mean"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({3, 4}, 70)},
                   [](Graph& g, const std::vector<Var>& v) { return slice_cols(g, v[0], 1, 3); },
                   "slice_cols"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({1}, 71), random_tensor({1}, 72)},
                   [](Graph& g, const std::vector<Var>& v) {
                     return weighted_sum(g, {v[0], v[1]}, {0.3f, -2.f});
                   },
                   "weighted_sum"));
}

TEST(OpGrad, Losses) {
  EXPECT_EQ(
      0, check_op(
             {random_tensor({3, 4}, 80), random_tensor({3, 4}, 81)},
             [](Graph& g, const std::vector<Var>& v) { return mse_loss(g, v[0], v[1]); }, "mse"));
  for (float smooth : {0.f, 0.1f})
    EXPECT_EQ(0, check_op(
                     {random_tensor({4, 5}, 82, -2.f, 2.f)},
                     [smooth](Graph& g, const std::vector<Var>& v) {
                       return cross_entropy(g, v[0], {0, 4, 2, 2}, smooth);
                     },
                     "cross_entropy"));
}

TEST(OpGrad, CrossEntropyKnownValue) {
  ParamStore store;
  std::vector<float> none;
  Graph g(store, none.data(), nullptr, none.data(), nullptr, Mode::kEval);
  // Uniform logits over K=4: loss = log 4 whatever the smoothing.
  Var z = g.constant(Tensor::zeros({2, 4}));
  EXPECT_NEAR(g.value(cross_entropy(g, z, {1, 3}, 0.f))[0], std::log(4.f), 1e-6f);
  EXPECT_NEAR(g.value(cross_entropy(g, z, {1, 3}, 0.2f))[0], std::log(4.f), 1e-6f);
  EXPECT_THROW(cross_entropy(g, z, {1, 4}, 0.f), std::invalid_argument);
}

TEST(OpGrad, GaussianSampleAndKl) {
  const Tensor noise = random_tensor({3, 4}, 90, -2.f, 2.f);
  EXPECT_EQ(0, check_op(
                   {random_tensor({3, 4}, 91), random_tensor({3, 4}, 92)},
                   [noise](Graph& g, const std::vector<Var>& v) {
                     return gaussian_sample(g, v[0], v[1], noise);
                   },
                   "reparameterisation"));
  EXPECT_EQ(
      0, check_op(
             {random_tensor({3, 4}, 93), random_tensor({3, 4}, 94)},
             [](Graph& g, const std::vector<Var>& v) { return kl_standard_normal(g, v[0], v[1]); },
             "kl"));
}

TEST(OpGrad, KlKnownValue) {
  ParamStore store;
  std::vector<float> none;
  Graph g(store, none.data(), nullptr, none.data(), nullptr, Mode::kEval);
  // mu = 1, logvar = 0 in each of 3 dims: KL = 0.5 * 3 = 1.5 per row.
  Var mu = g.constant(Tensor::full({2, 3}, 1.f));
  Var lv = g.constant(Tensor::zeros({2, 3}));
  EXPECT_NEAR(g.value(kl_standard_normal(g, mu, lv))[0], 1.5f, 1e-6f);
}

// PPO's fused loss, policy rows on both sides of the clip (ratios 0.61-1.65, none near the
// kinks at 0.8 and 1.2: the clipped rows have no policy gradient, the others do) and with and
// without the entropy bonus.
TEST(OpGrad, PpoLoss) {
  const Tensor z = random_tensor({6, 4}, 90, -2.f, 2.f);
  const Tensor v = random_tensor({6, 1}, 91);
  const std::vector<float> lp = log_softmax_rows(z);
  PpoTargets t;
  t.actions = {0, 3, 1, 2, 2, 1};
  const float log_ratio[6] = {0.f, -0.5f, 0.5f, -0.05f, -0.4f, 0.4f};
  t.advantages = {1.f, -0.7f, -1.2f, -0.3f, 0.9f, 0.8f};  // rows 1 and 5 are clipped
  t.returns = {0.5f, -1.f, 2.f, 0.f, 0.3f, -0.2f};
  for (int r = 0; r < 6; ++r)
    t.old_logp.push_back(lp[static_cast<size_t>(r) * 4 + t.actions[static_cast<size_t>(r)]] -
                         log_ratio[r]);
  for (float ent : {0.f, 0.05f}) {
    const PpoLossConfig c{0.2f, 0.5f, ent};
    EXPECT_EQ(0, check_op(
                     {z, v},
                     [&t, c](Graph& g, const std::vector<Var>& x) {
                       return ppo_loss(g, x[0], x[1], t, c);
                     },
                     "ppo_loss"));
  }
}

// One row, two equal logits, acted on by the same policy (ratio 1): loss = -A + vf_coef *
// 0.5 (v - R)^2 - ent_coef * ln 2, nothing clipped, no KL.
TEST(OpGrad, PpoLossKnownValue) {
  ParamStore store;
  std::vector<float> none;
  Graph g(store, none.data(), nullptr, none.data(), nullptr, Mode::kEval);
  const Var z = g.constant(Tensor::zeros({1, 2}));
  const Var v = g.constant(Tensor::full({1, 1}, 1.5f));
  PpoTargets t{{1}, {std::log(0.5f)}, {2.f}, {0.5f}};
  PpoLossStats st;
  const float loss = g.value(ppo_loss(g, z, v, t, PpoLossConfig{0.2f, 0.5f, 0.01f}, &st))[0];
  EXPECT_NEAR(loss, -2.f + 0.5f * 0.5f * 1.f - 0.01f * std::log(2.f), 1e-6f);
  EXPECT_NEAR(st.entropy, std::log(2.0), 1e-6);
  EXPECT_NEAR(st.approx_kl, 0.0, 1e-7);
  EXPECT_EQ(st.clip_fraction, 0.0);
  t.actions = {2};
  EXPECT_THROW(ppo_loss(g, z, v, t, PpoLossConfig{}), std::invalid_argument);
}

}  // namespace
}  // namespace laof::nn
