#pragma once
// The U-Net of LAPO's world model, used by LAOF for the FDM and the flow decoder.
//
//   ResidualLayer(c, h):  y = x + conv3x3_{h->c}(relu(conv3x3_{c->h}(relu(x))))
//   DownBlock(in, out):   relu(maxpool2x2(res(bn(conv3x3_{in->out}(x)))))     H -> H/2
//   UpBlock(in, out):     relu(res(bn(convT2x2_{in->out}(x))))                 H -> 2H
//   (res = ResidualLayer(out, out/2))
//
// UNet(in_ch, latent, base b, size S = 2^L):  state s [N,in_ch,S,S] (in_ch may be 0), z [N,latent]
//   x0 = concat(s, broadcast(z))             (never materialised: conv2d_broadcast)
//   d_i = DownBlock_i(d_{i-1}), widths b, 2b, ..., 2^{L-2} b, sizes S/2 ... 2      (L-1 blocks)
//   bottleneck: conv k=2 p=0 -> 2^{L-1} b at 1x1; its skip is replaced by z (as LAPO does)
//   u_0 = UpBlock(concat(bottleneck, z))                               -> 2^{L-2} b at 2x2
//   u_i = UpBlock(concat(u_{i-1}, d_{L-1-i}))  for i = 1..L-1; the last gives b at S x S
//   out = tanh(conv1x1_{b->out}(relu(res(conv3x3_{b+in_ch -> b}(concat(u, s)))))) / 2
// For S = 64, b = 24, in_ch = 3, latent 128: widths 24..384, 768 at the bottleneck (the
// paper's PROCGEN FDM). The flow decoder is the same net with in_ch = 0.
#include <string>
#include <vector>

#include "nn/modules.h"

namespace laof::nn {

struct ResidualLayer {
  Conv2d conv0, conv1;
  ResidualLayer() = default;
  ResidualLayer(ParamStore& s, const std::string& name, int channels, int hidden);
  Var operator()(Graph& g, Var x) const;
};

struct DownBlock {
  Conv2d conv;
  BatchNorm2d bn;
  ResidualLayer res;
  DownBlock() = default;
  DownBlock(ParamStore& s, const std::string& name, int in, int out);
  // x_img and z: the first block sees concat(x_img, broadcast(z)); later blocks pass z invalid.
  Var operator()(Graph& g, Var x, Var z = Var{}, int height = 0, int width = 0) const;
};

struct UpBlock {
  ConvTranspose2x2 conv;
  BatchNorm2d bn;
  ResidualLayer res;
  UpBlock() = default;
  UpBlock(ParamStore& s, const std::string& name, int in, int out);
  Var operator()(Graph& g, Var x) const;
};

struct UNet {
  int in_channels = 0, latent_dim = 0, base = 0, size = 0, out_channels = 3;
  std::vector<DownBlock> down;
  Conv2d bottleneck;
  std::vector<UpBlock> up;
  Conv2d final_conv;
  ResidualLayer final_res;
  Conv2d out_conv;
  UNet() = default;
  UNet(ParamStore& s, const std::string& name, int in_channels_, int latent_dim_, int base_,
       int size_, int out_channels_ = 3);
  // state: [N,in_channels,S,S] (invalid when in_channels == 0); z: [N,latent_dim].
  // Returns [N,out_channels,S,S] in (-0.5, 0.5).
  Var operator()(Graph& g, Var state, Var z) const;
};

}  // namespace laof::nn
