// The transformer building blocks (issue 18): every op against finite differences (elementwise
// mode: all of them are smooth), known values for attention and GELU, and the blocks and the
// spatio-temporal encoder in directional mode over all parameters and inputs.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "common/gradcheck.h"
#include "nn/blocks/transformer.h"
#include "nn/ops/attention.h"
#include "nn/ops/elementwise.h"
#include "nn/ops/tokens.h"

namespace laof::nn {
namespace {
using testing::grad_check;
using testing::GradCheckOptions;
using testing::random_tensor;

using testing::check_module;
using testing::check_op;

// Forward only, no gradients.
Tensor run(const std::vector<Tensor>& inputs,
           const std::function<Var(Graph&, const std::vector<Var>&)>& f) {
  static const ParamStore empty_store;
  Graph g(empty_store, nullptr, nullptr, nullptr, nullptr, Mode::kEval);
  std::vector<Var> vs;
  for (const Tensor& t : inputs) vs.push_back(g.constant(t));
  return g.value(f(g, vs));
}

TEST(OpGrad, Attention) {
  GradCheckOptions o;
  o.max_elements = 60;
  for (const int heads : {1, 2, 3}) {
    EXPECT_EQ(0, check_op(
                     {random_tensor({2, 3, 6}, 1, -1.5f, 1.5f),
                      random_tensor({2, 4, 6}, 2, -1.5f, 1.5f), random_tensor({2, 4, 6}, 3)},
                     [heads](Graph& g, const std::vector<Var>& v) {
                       return attention(g, v[0], v[1], v[2], heads);
                     },
                     "attention heads " + std::to_string(heads), o));
  }
  // Self-attention: one tensor as query, key and value, so three gradients add up in it.
  EXPECT_EQ(
      0, check_op(
             {random_tensor({2, 5, 4}, 4)},
             [](Graph& g, const std::vector<Var>& v) { return attention(g, v[0], v[0], v[0], 2); },
             "self-attention", o));
}

TEST(Attention, KnownValues) {
  // Equal keys: every query attends uniformly, so each output row is the mean of v's rows.
  Tensor q = random_tensor({1, 2, 4}, 5);
  Tensor k = Tensor::full({1, 3, 4}, 0.3f);
  Tensor v = Tensor::from({1, 3, 4}, {1, 2, 3, 4, 5, 6, 7, 8, 0, -2, 2, -6});
  const Tensor y = run({q, k, v}, [](Graph& g, const std::vector<Var>& x) {
    return attention(g, x[0], x[1], x[2], 2);
  });
  const float mean[4] = {2.f, 2.f, 4.f, 2.f};
  for (int t = 0; t < 2; ++t)
    for (int c = 0; c < 4; ++c) EXPECT_NEAR(y[t * 4 + c], mean[c], 1e-5f) << t << " " << c;
  // A key far ahead of the others takes all the weight, without overflow: scores of ~1e4.
  Tensor q2 = Tensor::from({1, 1, 2}, {100.f, 100.f});
  Tensor k2 = Tensor::from({1, 3, 2}, {1.f, 1.f, 60.f, 60.f, -1.f, 0.f});
  Tensor v2 = Tensor::from({1, 3, 2}, {1.f, 2.f, 3.f, 4.f, 5.f, 6.f});
  const Tensor y2 = run({q2, k2, v2}, [](Graph& g, const std::vector<Var>& x) {
    return attention(g, x[0], x[1], x[2], 1);
  });
  EXPECT_FLOAT_EQ(y2[0], 3.f);
  EXPECT_FLOAT_EQ(y2[1], 4.f);
  // By hand, one head of width 1: scores q k = (0, 1) / sqrt(1), softmax (1, e) / (1 + e).
  const Tensor y3 =
      run({Tensor::from({1, 1, 1}, {1.f}), Tensor::from({1, 2, 1}, {0.f, 1.f}),
           Tensor::from({1, 2, 1}, {10.f, 20.f})},
          [](Graph& g, const std::vector<Var>& x) { return attention(g, x[0], x[1], x[2], 1); });
  const double e = std::exp(1.0);
  EXPECT_NEAR(y3[0], (10.0 + 20.0 * e) / (1.0 + e), 1e-4);
}

TEST(Attention, BadShapesAreClearErrors) {
  auto what = [](Shape q, Shape k, int heads) -> std::string {
    try {
      run({Tensor::zeros(q), Tensor::zeros(k), Tensor::zeros(k)},
          [heads](Graph& g, const std::vector<Var>& x) {
            return attention(g, x[0], x[1], x[2], heads);
          });
    } catch (const std::exception& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(what({1, 2, 6}, {1, 3, 5}, 1).find("do not fit"), std::string::npos);
  EXPECT_NE(what({1, 2, 6}, {1, 3, 6}, 4).find("not a multiple of 4 heads"), std::string::npos);
}

TEST(OpGrad, GeluAndKnownValues) {
  EXPECT_EQ(0, check_op(
                   {random_tensor({3, 7}, 6, -3.f, 3.f)},
                   [](Graph& g, const std::vector<Var>& v) { return gelu(g, v[0]); }, "gelu"));
  const Tensor y = run({Tensor::from({4}, {0.f, 1.f, -1.f, 3.f})},
                       [](Graph& g, const std::vector<Var>& v) { return gelu(g, v[0]); });
  // x Phi(x): Phi(1) = 0.8413447, Phi(3) = 0.9986501.
  EXPECT_FLOAT_EQ(y[0], 0.f);
  EXPECT_NEAR(y[1], 0.8413447f, 1e-6f);
  EXPECT_NEAR(y[2], -0.1586553f, 1e-6f);
  EXPECT_NEAR(y[3], 3.f * 0.9986501f, 1e-5f);
}

TEST(OpGrad, TokenOps) {
  EXPECT_EQ(0, check_op(
                   {random_tensor({2, 3, 2, 4}, 7)},
                   [](Graph& g, const std::vector<Var>& v) { return tokens_from_map(g, v[0]); },
                   "tokens_from_map"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({2, 3, 4, 2}, 9)},
                   [](Graph& g, const std::vector<Var>& v) { return swap_axes12(g, v[0]); },
                   "swap_axes12"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({3, 4, 2}, 10), random_tensor({4, 2}, 11)},
                   [](Graph& g, const std::vector<Var>& v) { return add_broadcast(g, v[0], v[1]); },
                   "add_broadcast"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({2, 5, 3}, 12)},
                   [](Graph& g, const std::vector<Var>& v) { return slice_tokens(g, v[0], 1, 4); },
                   "slice_tokens"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({2, 2, 3}, 13), random_tensor({2, 3, 3}, 14)},
                   [](Graph& g, const std::vector<Var>& v) {
                     return concat_tokens(g, {v[0], v[1], v[0]});
                   },
                   "concat_tokens"));
}

TEST(OpGrad, UnpatchifyAndAddToTokens) {
  EXPECT_EQ(0,
            check_op(
                {random_tensor({2, 6, 8}, 16)},
                [](Graph& g, const std::vector<Var>& v) { return unpatchify(g, v[0], 2, 2, 2, 3); },
                "unpatchify"));
  EXPECT_EQ(0, check_op(
                   {random_tensor({2, 3, 4}, 17), random_tensor({2, 4}, 18)},
                   [](Graph& g, const std::vector<Var>& v) { return add_to_tokens(g, v[0], v[1]); },
                   "add_to_tokens"));
}

TEST(Tokens, LayoutsAreTheOnesStated) {
  // [1, C=2, H=2, W=3]: value = 100 c + 10 y + x.
  std::vector<float> m;
  for (int c = 0; c < 2; ++c)
    for (int y = 0; y < 2; ++y)
      for (int x = 0; x < 3; ++x) m.push_back(100.f * c + 10.f * y + x);
  const Tensor map = Tensor::from({1, 2, 2, 3}, m);
  const Tensor tok =
      run({map}, [](Graph& g, const std::vector<Var>& v) { return tokens_from_map(g, v[0]); });
  ASSERT_EQ(tok.shape(), (Shape{1, 6, 2}));
  EXPECT_EQ(tok[4 * 2 + 1], 100.f + 10.f + 1.f);  // token 4 = pixel (1, 1), channel 1
  for (int i = 0; i < 6; ++i)                     // every token is its pixel's channels
    for (int c = 0; c < 2; ++c) EXPECT_EQ(tok[i * 2 + c], map[c * 6 + i]) << i << " " << c;
  // swap_axes12 on [1, 2, 3, 1]: y[0, c, b] = x[0, b, c].
  const Tensor sw = run({Tensor::from({1, 2, 3, 1}, {0, 1, 2, 3, 4, 5})},
                        [](Graph& g, const std::vector<Var>& v) { return swap_axes12(g, v[0]); });
  ASSERT_EQ(sw.shape(), (Shape{1, 3, 2, 1}));
  const float want[6] = {0, 3, 1, 4, 2, 5};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(sw[i], want[i]);
  // unpatchify is the inverse of cutting an image into p x p patches: a patch embedding of
  // kernel p, stride p and identity weights (each output channel one input pixel), undone.
  const Tensor img = random_tensor({1, 2, 4, 6}, 19);
  std::vector<float> tokv;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 3; ++j)
      for (int c = 0; c < 2; ++c)
        for (int u = 0; u < 2; ++u)
          for (int v = 0; v < 2; ++v) tokv.push_back(img[(c * 4 + i * 2 + u) * 6 + j * 2 + v]);
  const Tensor un = run({Tensor::from({1, 6, 8}, tokv)}, [](Graph& g, const std::vector<Var>& v) {
    return unpatchify(g, v[0], 2, 2, 2, 3);
  });
  ASSERT_EQ(un.shape(), img.shape());
  for (int64_t i = 0; i < img.size(); ++i) EXPECT_EQ(un[i], img[i]);
}

GradCheckOptions directional() {
  GradCheckOptions o;
  o.directions = 6;
  o.eps = 1e-3f;
  o.rtol = 1e-2f;
  o.atol = 1e-3f;
  return o;
}

TEST(BlockGrad, SelfAttentionAndTransformerBlock) {
  ParamStore s;
  SelfAttention attn(s, "attn", 8, 2);
  TransformerBlock block(s, "block", 8, 2, 16);
  GradCheckOptions o;
  o.max_elements = 40;
  EXPECT_EQ(0, check_module(
                   s, {random_tensor({2, 3, 8}, 20)},
                   [&](Graph& g, const std::vector<Var>& v) { return block(g, attn(g, v[0])); },
                   "attention + block, elementwise", o));
  EXPECT_EQ(0, check_module(
                   s, {random_tensor({2, 3, 8}, 21)},
                   [&](Graph& g, const std::vector<Var>& v) { return block(g, attn(g, v[0])); },
                   "attention + block, directional", directional()));
}

SpatioTemporalConfig tiny_st() {
  SpatioTemporalConfig c;
  c.frame_channels = 3;
  c.image_size = 8;
  c.t = TransformerDims{4, 8, 2, 2, 16};
  c.features = 5;
  return c;
}

TEST(BlockGrad, SpatioTemporalEncoder) {
  ParamStore s;
  SpatioTemporalEncoder enc(s, "idm", tiny_st());
  EXPECT_EQ(enc.tokens, 5);  // (8 / 4)^2 patches and the latent token
  EXPECT_EQ(0, check_module(
                   s, {random_tensor({2, 6, 8, 8}, 22)},
                   [&](Graph& g, const std::vector<Var>& v) { return enc(g, v[0]); },
                   "spatio-temporal encoder", directional()));
}

TEST(BlockGrad, SpatialTransformerDecoder) {
  for (const int state : {3, 0}) {
    ParamStore s;
    SpatialDecoderConfig c;
    c.state_channels = state;
    c.latent = 4;
    c.out_channels = 3;
    c.image_size = 8;
    c.t = TransformerDims{4, 8, 2, 1, 16};
    SpatialTransformerDecoder dec(s, "fdm", c);
    std::vector<Tensor> in = {random_tensor({2, 4}, 24)};
    if (state > 0) in.push_back(random_tensor({2, 3, 8, 8}, 25));
    EXPECT_EQ(0, check_module(
                     s, in,
                     [&](Graph& g, const std::vector<Var>& v) {
                       return dec(g, state > 0 ? v[1] : Var{}, v[0]);
                     },
                     "spatial decoder, state channels " + std::to_string(state), directional()));
  }
}

// The encoder reads both frames: changing o_t+1 alone changes the output, and so does
// swapping the frames (the temporal embedding tells them apart).
TEST(SpatioTemporalEncoder, ReadsBothFramesInOrder) {
  ParamStore s;
  SpatioTemporalEncoder enc(s, "idm", tiny_st());
  const std::vector<float> params = s.init_params(1);
  auto forward = [&](const Tensor& x) {
    Graph g(s, params.data(), nullptr, nullptr, nullptr, Mode::kEval);
    return g.value(enc(g, g.constant(x)));
  };
  Tensor x = random_tensor({1, 6, 8, 8}, 23);
  Tensor next_changed = x.clone(), swapped = x.clone();
  for (int i = 3 * 64; i < 6 * 64; ++i) next_changed[i] += 0.5f;
  for (int i = 0; i < 3 * 64; ++i) std::swap(swapped[i], swapped[i + 3 * 64]);
  const Tensor a = forward(x), b = forward(next_changed), c = forward(swapped);
  double db = 0, dc = 0;
  for (int i = 0; i < a.size(); ++i) {
    db += std::fabs(a[i] - b[i]);
    dc += std::fabs(a[i] - c[i]);
  }
  EXPECT_GT(db, 1e-3);
  EXPECT_GT(dc, 1e-3);
  // A wrong input is an error naming the shape wanted.
  try {
    forward(Tensor::zeros({1, 3, 8, 8}));
    ADD_FAILURE() << "no error for 3 channels";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("[N,6,8,8]"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace laof::nn
