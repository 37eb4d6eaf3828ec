#include "nn/blocks/unet.h"

#include <stdexcept>

#include "nn/ops/elementwise.h"
#include "nn/ops/pool.h"

namespace laof::nn {

ResidualLayer::ResidualLayer(ParamStore& s, const std::string& name, int channels, int hidden)
    : conv0(s, name + ".conv0", channels, hidden, 3, 1, 1),
      conv1(s, name + ".conv1", hidden, channels, 3, 1, 1) {}

Var ResidualLayer::operator()(Graph& g, Var x) const {
  return add(g, x, conv1(g, relu(g, conv0(g, relu(g, x)))));
}

DownBlock::DownBlock(ParamStore& s, const std::string& name, int in, int out)
    : conv(s, name + ".conv", in, out, 3, 1, 1),
      bn(s, name + ".bn", out),
      res(s, name + ".res", out, out / 2) {}

Var DownBlock::operator()(Graph& g, Var x, Var z, int height, int width) const {
  Var c = z.valid() ? conv.broadcast(g, x, z, height, width) : conv(g, x);
  return relu(g, max_pool2d(g, res(g, bn(g, c)), 2, 2, 0));
}

UpBlock::UpBlock(ParamStore& s, const std::string& name, int in, int out)
    : conv(s, name + ".conv", in, out),
      bn(s, name + ".bn", out),
      res(s, name + ".res", out, out / 2) {}

Var UpBlock::operator()(Graph& g, Var x) const {
  return relu(g, res(g, bn(g, conv(g, x))));
}

UNet::UNet(ParamStore& s, const std::string& name, int in_channels_, int latent_dim_, int base_,
           int size_, int out_channels_)
    : in_channels(in_channels_),
      latent_dim(latent_dim_),
      base(base_),
      size(size_),
      out_channels(out_channels_) {
  int levels = 0;
  while ((1 << levels) < size) ++levels;
  if ((1 << levels) != size || levels < 2)
    throw std::invalid_argument("UNet '" + name + "': size must be a power of two >= 4, got " +
                                std::to_string(size));
  if (base < 2 || latent_dim <= 0 || in_channels < 0)
    throw std::invalid_argument("UNet '" + name + "': bad widths");
  // Down path: L-1 blocks from S to 2.
  std::vector<int> widths;
  int c_in = in_channels + latent_dim;
  for (int i = 0; i < levels - 1; ++i) {
    const int w = base << i;
    down.emplace_back(s, name + ".down" + std::to_string(i), c_in, w);
    widths.push_back(w);
    c_in = w;
  }
  const int bott = base << (levels - 1);
  bottleneck = Conv2d(s, name + ".bottleneck", c_in, bott, 2, 1, 0);
  // Up path: L blocks from 1x1 to S.
  int x_ch = bott;
  for (int i = 0; i < levels; ++i) {
    const int incoming = i == 0 ? latent_dim : widths[static_cast<size_t>(levels - 1 - i)];
    const int out = i == levels - 1 ? base : widths[static_cast<size_t>(levels - 2 - i)];
    up.emplace_back(s, name + ".up" + std::to_string(i), x_ch + incoming, out);
    x_ch = out;
  }
  final_conv = Conv2d(s, name + ".final_conv", base + in_channels, base, 3, 1, 1);
  final_res = ResidualLayer(s, name + ".final_res", base, base / 2);
  out_conv = Conv2d(s, name + ".out_conv", base, out_channels, 1, 1, 0);
}

Var UNet::operator()(Graph& g, Var state, Var z) const {
  const Tensor& zv = g.value(z);
  if (zv.rank() != 2 || zv.dim(1) != latent_dim)
    throw std::invalid_argument("UNet: latent must be [N," + std::to_string(latent_dim) +
                                "], got " + to_string(zv.shape()));
  if (in_channels > 0)
    check_shape(g.value(state), {zv.dim(0), in_channels, size, size}, "UNet state");
  const int n = zv.dim(0);
  std::vector<Var> skips;
  Var x = down[0](g, in_channels > 0 ? state : Var{}, z, size, size);
  skips.push_back(x);
  for (size_t i = 1; i < down.size(); ++i) {
    x = down[i](g, x);
    skips.push_back(x);
  }
  x = bottleneck(g, x);  // [N, bott, 1, 1]
  Var z11 = reshape(g, z, {n, latent_dim, 1, 1});
  x = up[0](g, concat_channels(g, {x, z11}));
  for (size_t i = 1; i < up.size(); ++i)
    x = up[i](g, concat_channels(g, {x, skips[skips.size() - i]}));
  if (in_channels > 0) x = concat_channels(g, {x, state});
  x = out_conv(g, relu(g, final_res(g, final_conv(g, x))));
  return scale(g, tanh_op(g, x), 0.5f);
}

}  // namespace laof::nn
