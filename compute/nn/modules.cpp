#include "nn/modules.h"

#include <cmath>

#include "nn/ops/conv.h"
#include "nn/ops/linear.h"
#include "nn/ops/norm.h"

namespace laof::nn {
namespace {
Init fan_in_uniform(int fan_in) {
  return Init::uniform(1.f / std::sqrt(static_cast<float>(fan_in)));
}
Var opt_param(Graph& g, ParamId id) {
  return id >= 0 ? g.param(id) : Var{};
}
}  // namespace

Linear::Linear(ParamStore& s, const std::string& name, int in_features, int out_features, bool bias)
    : in(in_features), out(out_features) {
  w = s.add_param(name + ".weight", {out, in}, fan_in_uniform(in));
  if (bias) b = s.add_param(name + ".bias", {out}, fan_in_uniform(in));
}

Var Linear::operator()(Graph& g, Var x) const {
  return linear(g, x, g.param(w), opt_param(g, b));
}

Conv2d::Conv2d(ParamStore& s, const std::string& name, int in_ch, int out_ch, int kernel,
               int stride_, int pad_, bool bias)
    : in(in_ch), out(out_ch), k(kernel), stride(stride_), pad(pad_) {
  w = s.add_param(name + ".weight", {out, in, k, k}, fan_in_uniform(in * k * k));
  if (bias) b = s.add_param(name + ".bias", {out}, fan_in_uniform(in * k * k));
}

Var Conv2d::operator()(Graph& g, Var x) const {
  return conv2d(g, x, g.param(w), opt_param(g, b), stride, pad);
}

Var Conv2d::broadcast(Graph& g, Var x_img, Var z, int height, int width) const {
  return conv2d_broadcast(g, x_img, z, g.param(w), opt_param(g, b), height, width, stride, pad);
}

ConvTranspose2x2::ConvTranspose2x2(ParamStore& s, const std::string& name, int in_ch, int out_ch)
    : in(in_ch), out(out_ch) {
  // PyTorch computes ConvTranspose2d's fan-in from weight dim 1 (= out channels) * k * k.
  w = s.add_param(name + ".weight", {in, out, 2, 2}, fan_in_uniform(out * 4));
  b = s.add_param(name + ".bias", {out}, fan_in_uniform(out * 4));
}

Var ConvTranspose2x2::operator()(Graph& g, Var x) const {
  return conv_transpose2x2(g, x, g.param(w), g.param(b));
}

BatchNorm2d::BatchNorm2d(ParamStore& s, const std::string& name, int channels_, float momentum_,
                         float eps_)
    : channels(channels_), momentum(momentum_), eps(eps_) {
  gamma = s.add_param(name + ".weight", {channels}, Init::constant(1.f));
  beta = s.add_param(name + ".bias", {channels}, Init::zeros());
  running_mean = s.add_buffer(name + ".running_mean", {channels}, Init::zeros());
  running_var = s.add_buffer(name + ".running_var", {channels}, Init::constant(1.f));
  moments = s.add_stat(name + ".moments", {2, channels});
  const int64_t rm = s.buffers.slot(running_mean).offset, rv = s.buffers.slot(running_var).offset;
  const int64_t st = s.stats.slot(moments).offset;
  const int c = channels;
  const float mom = momentum;
  s.add_stats_hook([rm, rv, st, c, mom](const float* stats, int n_shards, float* buffers) {
    const float inv = 1.f / static_cast<float>(n_shards);
    for (int i = 0; i < c; ++i) {
      buffers[rm + i] = (1.f - mom) * buffers[rm + i] + mom * stats[st + i] * inv;
      buffers[rv + i] = (1.f - mom) * buffers[rv + i] + mom * stats[st + c + i] * inv;
    }
  });
}

Var BatchNorm2d::operator()(Graph& g, Var x) const {
  return batch_norm2d(g, x, g.param(gamma), g.param(beta), g.buffer(running_mean),
                      g.buffer(running_var), g.training() ? g.stat(moments) : nullptr, eps);
}

LayerNorm::LayerNorm(ParamStore& s, const std::string& name, int dim_, float eps_)
    : dim(dim_), eps(eps_) {
  gamma = s.add_param(name + ".weight", {dim}, Init::constant(1.f));
  beta = s.add_param(name + ".bias", {dim}, Init::zeros());
}

Var LayerNorm::operator()(Graph& g, Var x) const {
  return layer_norm(g, x, g.param(gamma), g.param(beta), eps);
}

}  // namespace laof::nn
