#pragma once
// Transformer blocks (issue 18: the paper's LIBERO half), built from the token ops
// (nn/ops/tokens.h) and attention (nn/ops/attention.h). Tokens are [B,T,D]; every linear layer
// and layer norm acts on each token (reshaped to [B*T, D]).
//
//   SelfAttention(D, heads):  q, k, v = x Wq + bq, x Wk + bk, x Wv + bv;
//                             y = attention(q, k, v, heads) Wo + bo              [B,T,D]
//   TransformerMlp(D, hidden): y = gelu(x W1 + b1) W2 + b2                        [B,T,D]
//   TransformerBlock(D, heads, hidden), pre-norm (as ViT / DINOv2):
//       x = x + SelfAttention(LayerNorm1(x));  y = x + TransformerMlp(LayerNorm2(x))
//   PatchEmbed(C, D, p):      conv p x p, stride p, [N,C,H,W] -> [N,(H/p)(W/p),D] tokens in
//                             row-major patch order (H and W multiples of p)
//   SpatioTemporalEncoder: the IDM of the paper's LIBERO half, on pixels with a learned patch
//     embedding (the paper feeds frozen DINOv2 features instead; training on the features of
//     compute/features is not built):
//       x [N, 2C, H, W] = (o_t, o_t+1) stacked on channels, as the CNN IDM takes them
//       frame f in {0,1}: [latent token; PatchEmbed(o_f)] + spatial position [P+1, D]
//                         + temporal embedding [D] of f          -> [N, 2, P+1, D]
//       `depth` layers, each a temporal block (attention across the two frames, per token
//       position) then a spatial block (attention within a frame, over its P+1 tokens), so
//       the latent tokens read out last have gathered the frames' per-patch comparison
//       y = fc(LayerNorm([latent token of o_t; latent token of o_t+1]))  [N, features]
//   SpatialTransformerDecoder: the FDM and the flow decoder of that half, on pixels: state
//     s [N,Cs,H,W] (Cs may be 0: the flow decoder sees only the latent) and latent z [N,Dz]
//       t = PatchEmbed(s) (zeros without a state) + position [P, D] + Linear_{Dz->D}(z) on
//           every token                                                    [N, P, D]
//       `depth` transformer blocks over the P tokens (spatial attention)
//       y = tanh(unpatchify(Linear_{D->Co p^2}(LayerNorm(t)))) / 2         [N, Co, H, W]
//     (the output range [-0.5, 0.5] of the frames and flow images, as the U-Net's)
//     Initial values: linear and conv layers as PyTorch's defaults; the latent token and the
//     embeddings U(-a, a) with a = 0.02 sqrt 3 (std 0.02, as ViT's); layer norms 1 and 0.
#include <string>
#include <vector>

#include "nn/modules.h"

namespace laof::nn {

struct SelfAttention {
  Linear q, k, v, out;
  int dim = 0, heads = 1;
  SelfAttention() = default;
  SelfAttention(ParamStore& s, const std::string& name, int dim_, int heads_);
  Var operator()(Graph& g, Var x) const;
};

struct TransformerMlp {
  Linear fc1, fc2;
  TransformerMlp() = default;
  TransformerMlp(ParamStore& s, const std::string& name, int dim, int hidden);
  Var operator()(Graph& g, Var x) const;
};

struct TransformerBlock {
  LayerNorm ln1, ln2;
  SelfAttention attn;
  TransformerMlp mlp;
  TransformerBlock() = default;
  TransformerBlock(ParamStore& s, const std::string& name, int dim, int heads, int hidden);
  Var operator()(Graph& g, Var x) const;
};

struct PatchEmbed {
  Conv2d proj;
  int patch = 1;
  PatchEmbed() = default;
  PatchEmbed(ParamStore& s, const std::string& name, int in_channels, int dim, int patch_);
  Var operator()(Graph& g, Var x) const;
};

// The shape both transformers share (model.transformer in a job spec).
struct TransformerDims {
  int patch = 8;         // pixels per patch side
  int dim = 64;          // token width
  int heads = 4;         // attention heads (divide dim)
  int depth = 2;         // layers (IDM: temporal + spatial block each) or blocks
  int mlp_hidden = 128;  // hidden width of each block's MLP
};

struct SpatioTemporalConfig {
  int frame_channels = 3;  // C: channels of one frame (the input has 2C)
  int image_size = 32;     // H = W
  TransformerDims t;
  int features = 256;
};

struct SpatioTemporalEncoder {
  SpatioTemporalConfig cfg;
  PatchEmbed patch;
  ParamId latent_token = -1, spatial_pos = -1, temporal_pos = -1;
  std::vector<TransformerBlock> spatial, temporal;
  LayerNorm ln_out;
  Linear head;
  int tokens = 0;  // P + 1 per frame
  SpatioTemporalEncoder() = default;
  SpatioTemporalEncoder(ParamStore& s, const std::string& name, const SpatioTemporalConfig& c);
  Var operator()(Graph& g, Var x) const;  // from_trunk(trunk(x))
  // LayerNorm([latent token of o_t; latent token of o_t+1]): [N, 2 dim], the head's input.
  Var trunk(Graph& g, Var x) const;
  Var from_trunk(Graph& g, Var trunk_out) const;  // Linear: [N, features]
};

struct SpatialDecoderConfig {
  int state_channels = 3;  // Cs (0: no state)
  int latent = 128;        // Dz
  int out_channels = 3;    // Co
  int image_size = 32;
  TransformerDims t;
};

struct SpatialTransformerDecoder {
  SpatialDecoderConfig cfg;
  PatchEmbed patch;  // only with a state
  ParamId pos = -1;
  Linear from_latent, to_pixels;
  std::vector<TransformerBlock> blocks;
  LayerNorm ln_out;
  int side = 0;  // patches per row
  SpatialTransformerDecoder() = default;
  SpatialTransformerDecoder(ParamStore& s, const std::string& name, const SpatialDecoderConfig& c);
  // state may be invalid when cfg.state_channels is 0.
  Var operator()(Graph& g, Var state, Var z) const;
};

}  // namespace laof::nn
