#pragma once
// Multi-head scaled dot-product attention (Vaswani et al. 2017), the core of the transformer
// blocks (nn/blocks/transformer.h).
//
// attention(q, k, v, heads)    q [B,T,D], k [B,S,D], v [B,S,D], D = heads * dh  ->  y [B,T,D]
//   For each batch b and head h (the columns h dh .. (h+1) dh - 1 of q, k, v):
//     A = q_h k_h^T / sqrt(dh)                      [T,S]
//     P = softmax over each row of A, computed as exp(A - max_row A) / sum: no overflow
//     y_h = P v_h                                   [T,dh]
//   and y is the heads side by side, as PyTorch's MultiheadAttention before its out_proj.
// Backward (P kept from the forward):
//     dv_h = P^T dy_h,  dP = dy_h v_h^T,  dA = P o (dP - rowsum(dP o P)),
//     dq_h = dA k_h / sqrt(dh),  dk_h = dA^T q_h / sqrt(dh).
// Single-threaded and deterministic (one micro-shard's work, like every op); the row sums run
// in index order. FLOPs counted (kernels/flops.h): 4 B T S D forward, 8 B T S D backward.
#include "nn/graph.h"

namespace laof::nn {
Var attention(Graph& g, Var q, Var k, Var v, int heads);
}  // namespace laof::nn
