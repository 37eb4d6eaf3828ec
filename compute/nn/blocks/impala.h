#pragma once
// IMPALA CNN (Espeholt et al. 2018) as used by LAPO/LAOF for the IDM and the latent policy.
//   ImpalaResidual(c):  y = x + conv3x3(relu(conv3x3(relu(x))))              [N,c,H,W]
//   ImpalaStage(in,out): conv3x3(in->out) -> maxpool 3x3 s2 p1 -> residual -> residual
//                        [N,in,H,W] -> [N,out,ceil(H/2),ceil(W/2)]
//   ImpalaEncoder(in, channels, H, W, features):
//       stages -> flatten -> relu -> Linear(features) -> relu        [N,in,H,W] -> [N,features]
// The paper's PROCGEN IDM: in = 6 (o_t, o_t+1), channels (64,128,128), 64x64, features 256.
#include <string>
#include <vector>

#include "nn/modules.h"

namespace laof::nn {

struct ImpalaResidual {
  Conv2d conv0, conv1;
  ImpalaResidual() = default;
  ImpalaResidual(ParamStore& s, const std::string& name, int channels);
  Var operator()(Graph& g, Var x) const;
};

struct ImpalaStage {
  Conv2d conv;
  ImpalaResidual res0, res1;
  ImpalaStage() = default;
  ImpalaStage(ParamStore& s, const std::string& name, int in, int out);
  Var operator()(Graph& g, Var x) const;
};

struct ImpalaEncoder {
  std::vector<ImpalaStage> stages;
  Linear fc;
  int features = 0;
  ImpalaEncoder() = default;
  ImpalaEncoder(ParamStore& s, const std::string& name, int in_channels,
                const std::vector<int>& channels, int height, int width, int features_);
  Var operator()(Graph& g, Var x) const;  // from_trunk(trunk(x))
  // The stages, flattened, after the ReLU that feeds fc: [N, c*h*w] (the last stage's shape).
  Var trunk(Graph& g, Var x) const;
  Var from_trunk(Graph& g, Var trunk_out) const;  // relu(fc(trunk_out)): [N, features]
};

}  // namespace laof::nn
