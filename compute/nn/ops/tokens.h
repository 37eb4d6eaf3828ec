#pragma once
// Ops on token sequences [N,T,D] (N sequences of T tokens of width D), for the transformer
// blocks (nn/blocks/transformer.h). None has parameters of its own; the embeddings are
// parameters passed in.
//   gelu(x)                    y = x Phi(x) = x (1 + erf(x / sqrt 2)) / 2, exact (not the tanh
//                              approximation; as PyTorch's nn.GELU() and DINOv2)   any shape
//   tokens_from_map(x)         [N,C,H,W] -> [N,H*W,C], token i = pixel (i / W, i % W)
//   swap_axes12(x)             [A,B,C,D] -> [A,C,B,D] (spatial <-> temporal attention)
//   add_broadcast(x, p)        x [N, r...] + p [r...] for every n (positional embeddings)
//   add_to_tokens(x, z)        x [N,T,D] + z [N,D] on every token of sequence n (conditioning)
//   slice_tokens(x, b, e)      [N,T,D] -> [N,e-b,D], tokens [b, e)
//   concat_tokens({x_i})       [N,T_i,D] -> [N,sum T_i,D]
//   unpatchify(x, C, p, h, w)  [N,h*w,C*p*p] -> [N,C,h*p,w*p]: token i*w + j fills the patch
//                              (i, j), its value (c*p + u)*p + v the pixel (i*p + u, j*p + v)
//                              of channel c (the inverse of a p x p stride-p patching)
// Linear layers and layer norm apply to tokens through reshape to [N*T, D].
#include <vector>

#include "nn/graph.h"

namespace laof::nn {

Var gelu(Graph& g, Var x);
Var tokens_from_map(Graph& g, Var x);
Var swap_axes12(Graph& g, Var x);
Var add_broadcast(Graph& g, Var x, Var p);
Var add_to_tokens(Graph& g, Var x, Var z);
Var slice_tokens(Graph& g, Var x, int begin, int end);
Var concat_tokens(Graph& g, const std::vector<Var>& xs);
Var unpatchify(Graph& g, Var x, int channels, int patch, int height, int width);

}  // namespace laof::nn
