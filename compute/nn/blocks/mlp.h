#pragma once
// MLP: Linear layers with ReLU between them (none after the last).
//   dims = {d0, d1, ..., dk}: [N,d0] -> [N,dk]
// Action decoder 128-192-128-64-n, probe 128-128-128-n (reference-facts.md).
#include <string>
#include <vector>

#include "nn/modules.h"

namespace laof::nn {

struct Mlp {
  std::vector<Linear> layers;
  Mlp() = default;
  Mlp(ParamStore& s, const std::string& name, const std::vector<int>& dims);
  Var operator()(Graph& g, Var x) const;
};

}  // namespace laof::nn
