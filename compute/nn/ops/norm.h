#pragma once
// Normalisation ops.
//
// batch_norm2d(x, gamma, beta, ...)   x [N,C,H,W], gamma/beta [C]
//   train: mu_c, var_c = mean and biased variance of x[:,c] over this shard's N*H*W values;
//          y = gamma_c (x - mu_c) / sqrt(var_c + eps) + beta_c.
//          If stats_out is non-null, adds mu_c to stats_out[c] and the UNBIASED variance to
//          stats_out[C + c] (so summing shards and dividing by their count gives the
//          per-shard average used for the running statistics).
//   eval:  uses running_mean / running_var (buffers) instead; no stats written.
//   Batch statistics are per micro-shard by design (DEVELOPERS.md): results do not depend on
//   how shards are spread over threads or workers.
//
// layer_norm(x, gamma, beta)           x [N,D], gamma/beta [D]
//   y = gamma (x - mean_row) / sqrt(var_row + eps) + beta, biased row variance.
#include "nn/graph.h"

namespace laof::nn {
Var batch_norm2d(Graph& g, Var x, Var gamma, Var beta, const float* running_mean,
                 const float* running_var, float* stats_out, float eps);
Var layer_norm(Graph& g, Var x, Var gamma, Var beta, float eps);
}  // namespace laof::nn
