#include "nn/blocks/mlp.h"

#include <stdexcept>

#include "nn/ops/elementwise.h"

namespace laof::nn {

Mlp::Mlp(ParamStore& s, const std::string& name, const std::vector<int>& dims) {
  if (dims.size() < 2) throw std::invalid_argument("Mlp '" + name + "': need >= 2 dims");
  for (size_t i = 0; i + 1 < dims.size(); ++i)
    layers.emplace_back(s, name + ".l" + std::to_string(i), dims[i], dims[i + 1]);
}

Var Mlp::operator()(Graph& g, Var x) const {
  for (size_t i = 0; i < layers.size(); ++i) {
    x = layers[i](g, x);
    if (i + 1 < layers.size()) x = relu(g, x);
  }
  return x;
}

}  // namespace laof::nn
