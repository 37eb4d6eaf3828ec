#include "nn/blocks/transformer.h"

#include <cmath>
#include <stdexcept>

#include "nn/ops/attention.h"
#include "nn/ops/elementwise.h"
#include "nn/ops/tokens.h"

namespace laof::nn {
namespace {
// f applied to every token: [B,T,D] -> [B*T,D] -> f -> [B,T,D'].
template <class F>
Var per_token(Graph& g, Var x, const F& f) {
  const Shape s = g.value(x).shape();
  const Var y = f(reshape(g, x, {s[0] * s[1], s[2]}));
  return reshape(g, y, {s[0], s[1], g.value(y).dim(1)});
}

const float kEmbeddingBound = 0.02f * std::sqrt(3.f);  // U(-a, a) has std 0.02

// Row r of table [R, D] repeated n times: [n, D].
Var repeated_row(Graph& g, Var table, int r, int n) {
  const int R = g.value(table).dim(0), D = g.value(table).dim(1);
  const Var row = reshape(g, slice_tokens(g, reshape(g, table, {1, R, D}), r, r + 1), {1, D});
  return reshape(g, add_broadcast(g, g.constant(Tensor::zeros({n, 1, D})), row), {n, D});
}
}  // namespace

SelfAttention::SelfAttention(ParamStore& s, const std::string& name, int dim_, int heads_)
    : q(s, name + ".q", dim_, dim_),
      k(s, name + ".k", dim_, dim_),
      v(s, name + ".v", dim_, dim_),
      out(s, name + ".out", dim_, dim_),
      dim(dim_),
      heads(heads_) {
  if (heads < 1 || dim % heads != 0)
    throw std::invalid_argument("SelfAttention '" + name + "': width " + std::to_string(dim) +
                                " is not a multiple of " + std::to_string(heads) + " heads");
}

Var SelfAttention::operator()(Graph& g, Var x) const {
  auto lin = [&](const Linear& l) { return per_token(g, x, [&](Var t) { return l(g, t); }); };
  const Var a = attention(g, lin(q), lin(k), lin(v), heads);
  return per_token(g, a, [&](Var t) { return out(g, t); });
}

TransformerMlp::TransformerMlp(ParamStore& s, const std::string& name, int dim, int hidden)
    : fc1(s, name + ".fc1", dim, hidden), fc2(s, name + ".fc2", hidden, dim) {}

Var TransformerMlp::operator()(Graph& g, Var x) const {
  return per_token(g, x, [&](Var t) { return fc2(g, gelu(g, fc1(g, t))); });
}

TransformerBlock::TransformerBlock(ParamStore& s, const std::string& name, int dim, int heads,
                                   int hidden)
    : ln1(s, name + ".ln1", dim),
      ln2(s, name + ".ln2", dim),
      attn(s, name + ".attn", dim, heads),
      mlp(s, name + ".mlp", dim, hidden) {}

Var TransformerBlock::operator()(Graph& g, Var x) const {
  x = add(g, x, attn(g, per_token(g, x, [&](Var t) { return ln1(g, t); })));
  return add(g, x, mlp(g, per_token(g, x, [&](Var t) { return ln2(g, t); })));
}

PatchEmbed::PatchEmbed(ParamStore& s, const std::string& name, int in_channels, int dim, int patch_)
    : proj(s, name + ".proj", in_channels, dim, patch_, patch_, 0), patch(patch_) {}

Var PatchEmbed::operator()(Graph& g, Var x) const {
  const Tensor& xv = g.value(x);
  if (xv.rank() != 4 || xv.dim(2) % patch != 0 || xv.dim(3) % patch != 0)
    throw std::invalid_argument("PatchEmbed: input " + to_string(xv.shape()) +
                                " is not [N,C,H,W] with H and W multiples of the patch " +
                                std::to_string(patch));
  return tokens_from_map(g, proj(g, x));
}

SpatioTemporalEncoder::SpatioTemporalEncoder(ParamStore& s, const std::string& name,
                                             const SpatioTemporalConfig& c)
    : cfg(c) {
  if (c.t.patch < 1 || c.image_size % c.t.patch != 0)
    throw std::invalid_argument("SpatioTemporalEncoder '" + name + "': image size " +
                                std::to_string(c.image_size) + " is not a multiple of the patch " +
                                std::to_string(c.t.patch));
  if (c.t.depth < 1) throw std::invalid_argument("SpatioTemporalEncoder '" + name + "': depth < 1");
  const int side = c.image_size / c.t.patch;
  tokens = side * side + 1;
  patch = PatchEmbed(s, name + ".patch", c.frame_channels, c.t.dim, c.t.patch);
  latent_token = s.add_param(name + ".latent_token", {1, c.t.dim}, Init::uniform(kEmbeddingBound));
  spatial_pos =
      s.add_param(name + ".spatial_pos", {tokens, c.t.dim}, Init::uniform(kEmbeddingBound));
  temporal_pos = s.add_param(name + ".temporal_pos", {2, c.t.dim}, Init::uniform(kEmbeddingBound));
  for (int l = 0; l < c.t.depth; ++l) {
    spatial.emplace_back(s, name + ".spatial" + std::to_string(l), c.t.dim, c.t.heads,
                         c.t.mlp_hidden);
    temporal.emplace_back(s, name + ".temporal" + std::to_string(l), c.t.dim, c.t.heads,
                          c.t.mlp_hidden);
  }
  ln_out = LayerNorm(s, name + ".ln_out", 2 * c.t.dim);
  head = Linear(s, name + ".fc", 2 * c.t.dim, c.features);
}

Var SpatioTemporalEncoder::operator()(Graph& g, Var x) const {
  return from_trunk(g, trunk(g, x));
}

Var SpatioTemporalEncoder::from_trunk(Graph& g, Var trunk_out) const {
  return head(g, trunk_out);
}

Var SpatioTemporalEncoder::trunk(Graph& g, Var x) const {
  const Tensor& xv = g.value(x);
  const int C = cfg.frame_channels, D = cfg.t.dim, P1 = tokens;
  if (xv.rank() != 4 || xv.dim(1) != 2 * C || xv.dim(2) != cfg.image_size ||
      xv.dim(3) != cfg.image_size)
    throw std::invalid_argument("SpatioTemporalEncoder: input " + to_string(xv.shape()) +
                                " is not [N," + std::to_string(2 * C) + "," +
                                std::to_string(cfg.image_size) + "," +
                                std::to_string(cfg.image_size) + "]");
  const int N = xv.dim(0);
  const Var token = reshape(g, repeated_row(g, g.param(latent_token), 0, N), {N, 1, D});
  std::vector<Var> frames;
  for (int f = 0; f < 2; ++f) {
    Var t = concat_tokens(g, {token, patch(g, slice_channels(g, x, f * C, (f + 1) * C))});
    t = add_broadcast(g, t, g.param(spatial_pos));
    // The temporal embedding of frame f, the same for each of its tokens.
    frames.push_back(add_broadcast(g, t, repeated_row(g, g.param(temporal_pos), f, P1)));
  }
  // [N, 2 P1, D] = [N, 2, P1, D] in memory: frame 0's tokens, then frame 1's.
  Var h = concat_tokens(g, frames);
  // Temporal first: each patch position compares its two frames, then the spatial block lets
  // the latent token gather those comparisons (read out after the last spatial block, the
  // motion reaches it even at depth 1).
  for (int l = 0; l < cfg.t.depth; ++l) {
    Var tt = swap_axes12(g, reshape(g, h, {N, 2, P1, D}));                     // [N, P1, 2, D]
    tt = temporal[static_cast<size_t>(l)](g, reshape(g, tt, {N * P1, 2, D}));  // across frames
    h = reshape(g, swap_axes12(g, reshape(g, tt, {N, P1, 2, D})), {N * 2, P1, D});
    h = spatial[static_cast<size_t>(l)](g, h);  // within a frame
  }
  const Var read = slice_tokens(g, h, 0, 1);  // h is [2N, P1, D]: the latent tokens [2N, 1, D]
  return ln_out(g, reshape(g, read, {N, 2 * D}));
}

SpatialTransformerDecoder::SpatialTransformerDecoder(ParamStore& s, const std::string& name,
                                                     const SpatialDecoderConfig& c)
    : cfg(c) {
  if (c.t.patch < 1 || c.image_size % c.t.patch != 0)
    throw std::invalid_argument("SpatialTransformerDecoder '" + name + "': image size " +
                                std::to_string(c.image_size) + " is not a multiple of the patch " +
                                std::to_string(c.t.patch));
  side = c.image_size / c.t.patch;
  if (c.state_channels > 0)
    patch = PatchEmbed(s, name + ".patch", c.state_channels, c.t.dim, c.t.patch);
  pos = s.add_param(name + ".pos", {side * side, c.t.dim}, Init::uniform(kEmbeddingBound));
  from_latent = Linear(s, name + ".from_latent", c.latent, c.t.dim);
  for (int l = 0; l < c.t.depth; ++l)
    blocks.emplace_back(s, name + ".block" + std::to_string(l), c.t.dim, c.t.heads, c.t.mlp_hidden);
  ln_out = LayerNorm(s, name + ".ln_out", c.t.dim);
  to_pixels = Linear(s, name + ".to_pixels", c.t.dim, c.out_channels * c.t.patch * c.t.patch);
}

Var SpatialTransformerDecoder::operator()(Graph& g, Var state, Var z) const {
  const int N = g.value(z).dim(0), P = side * side;
  Var t;
  if (cfg.state_channels > 0) {
    const Tensor& sv = g.value(state);
    if (sv.rank() != 4 || sv.dim(0) != N || sv.dim(1) != cfg.state_channels ||
        sv.dim(2) != cfg.image_size || sv.dim(3) != cfg.image_size)
      throw std::invalid_argument(
          "SpatialTransformerDecoder: state " + to_string(sv.shape()) + " is not [" +
          std::to_string(N) + "," + std::to_string(cfg.state_channels) + "," +
          std::to_string(cfg.image_size) + "," + std::to_string(cfg.image_size) + "]");
    t = patch(g, state);
  } else {
    t = g.constant(Tensor::zeros({N, P, cfg.t.dim}));
  }
  t = add_to_tokens(g, add_broadcast(g, t, g.param(pos)), from_latent(g, z));
  for (const TransformerBlock& b : blocks) t = b(g, t);
  const Var px = per_token(g, t, [&](Var r) { return to_pixels(g, ln_out(g, r)); });
  return scale(g, tanh_op(g, unpatchify(g, px, cfg.out_channels, cfg.t.patch, side, side)), 0.5f);
}

}  // namespace laof::nn
