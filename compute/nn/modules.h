#pragma once
// Modules: parameterised ops that register their slots in a ParamStore at construction and
// keep only slot ids, so one module object serves any number of shards and threads.
// Initialisation follows PyTorch's defaults (U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights
// and biases of Linear / Conv2d / ConvTranspose2d; BN gamma 1, beta 0, running stats 0 / 1).
#include <string>

#include "nn/graph.h"
#include "nn/params.h"

namespace laof::nn {

struct Linear {  // [N,in] -> [N,out]
  ParamId w = -1, b = -1;
  int in = 0, out = 0;
  Linear() = default;
  Linear(ParamStore& s, const std::string& name, int in_features, int out_features,
         bool bias = true);
  Var operator()(Graph& g, Var x) const;
};

struct Conv2d {  // [N,in,H,W] -> [N,out,H',W'], square kernel k, zero padding
  ParamId w = -1, b = -1;
  int in = 0, out = 0, k = 3, stride = 1, pad = 1;
  Conv2d() = default;
  Conv2d(ParamStore& s, const std::string& name, int in_ch, int out_ch, int kernel, int stride_,
         int pad_, bool bias = true);
  Var operator()(Graph& g, Var x) const;
  // Input = concat(x_img [N,C1,H,W] (may be invalid), broadcast(z [N,C2])), C1 + C2 == in.
  Var broadcast(Graph& g, Var x_img, Var z, int height, int width) const;
};

struct ConvTranspose2x2 {  // [N,in,H,W] -> [N,out,2H,2W]
  ParamId w = -1, b = -1;
  int in = 0, out = 0;
  ConvTranspose2x2() = default;
  ConvTranspose2x2(ParamStore& s, const std::string& name, int in_ch, int out_ch);
  Var operator()(Graph& g, Var x) const;
};

struct BatchNorm2d {  // see batch_norm2d in nn/ops/norm.h
  ParamId gamma = -1, beta = -1;
  BufferId running_mean = -1, running_var = -1;
  StatId moments = -1;  // [2, C]: sum over shards of batch mean, of unbiased batch variance
  int channels = 0;
  float momentum = 0.1f, eps = 1e-5f;
  BatchNorm2d() = default;
  BatchNorm2d(ParamStore& s, const std::string& name, int channels_, float momentum_ = 0.1f,
              float eps_ = 1e-5f);
  Var operator()(Graph& g, Var x) const;
};

struct LayerNorm {  // [N,D] -> [N,D]
  ParamId gamma = -1, beta = -1;
  int dim = 0;
  float eps = 1e-5f;
  LayerNorm() = default;
  LayerNorm(ParamStore& s, const std::string& name, int dim_, float eps_ = 1e-5f);
  Var operator()(Graph& g, Var x) const;
};

}  // namespace laof::nn
