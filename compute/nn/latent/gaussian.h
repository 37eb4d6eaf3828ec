#pragma once
// Gaussian latent head (continuous latent actions).
//   h [N, in] -> Linear -> [mu | logvar], each [N, dim]
//   train: z = mu + noise * exp(logvar / 2), noise [N, dim] ~ N(0, 1) given by the caller
//          (drawn from the counter RNG keyed by (seed, step, shard), so it is reproducible);
//   eval:  z = mu.
//   kl = mean_n ( -1/2 * sum_d (1 + logvar - mu^2 - exp(logvar)) )   -> [1]
// The method weights kl (paper: 1e-6).
#include "nn/graph.h"
#include "nn/modules.h"

namespace laof::nn {

Var slice_cols(Graph& g, Var x, int begin, int end);  // [N,D] -> [N,end-begin]
Var gaussian_sample(Graph& g, Var mu, Var logvar, const Tensor& noise);
Var kl_standard_normal(Graph& g, Var mu, Var logvar);

struct GaussianOutput {
  Var z, mu, logvar, kl;
};

struct GaussianHead {
  Linear proj;
  int dim = 0;
  GaussianHead() = default;
  GaussianHead(ParamStore& s, const std::string& name, int in, int dim_);
  // noise may be undefined in eval mode.
  GaussianOutput operator()(Graph& g, Var h, const Tensor& noise) const;
};

}  // namespace laof::nn
