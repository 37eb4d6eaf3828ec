#include "nn/blocks/impala.h"

#include "nn/ops/elementwise.h"
#include "nn/ops/pool.h"

namespace laof::nn {

ImpalaResidual::ImpalaResidual(ParamStore& s, const std::string& name, int channels)
    : conv0(s, name + ".conv0", channels, channels, 3, 1, 1),
      conv1(s, name + ".conv1", channels, channels, 3, 1, 1) {}

Var ImpalaResidual::operator()(Graph& g, Var x) const {
  return add(g, x, conv1(g, relu(g, conv0(g, relu(g, x)))));
}

ImpalaStage::ImpalaStage(ParamStore& s, const std::string& name, int in, int out)
    : conv(s, name + ".conv", in, out, 3, 1, 1),
      res0(s, name + ".res0", out),
      res1(s, name + ".res1", out) {}

Var ImpalaStage::operator()(Graph& g, Var x) const {
  return res1(g, res0(g, max_pool2d(g, conv(g, x), 3, 2, 1)));
}

ImpalaEncoder::ImpalaEncoder(ParamStore& s, const std::string& name, int in_channels,
                             const std::vector<int>& channels, int height, int width, int features_)
    : features(features_) {
  int c = in_channels, h = height, w = width;
  for (size_t i = 0; i < channels.size(); ++i) {
    stages.emplace_back(s, name + ".stage" + std::to_string(i), c, channels[i]);
    c = channels[i];
    h = (h + 1) / 2;
    w = (w + 1) / 2;
  }
  fc = Linear(s, name + ".fc", c * h * w, features);
}

Var ImpalaEncoder::trunk(Graph& g, Var x) const {
  for (const auto& st : stages) x = st(g, x);
  return relu(g, flatten(g, x));
}

Var ImpalaEncoder::from_trunk(Graph& g, Var trunk_out) const {
  return relu(g, fc(g, trunk_out));
}

Var ImpalaEncoder::operator()(Graph& g, Var x) const {
  return from_trunk(g, trunk(g, x));
}

}  // namespace laof::nn
