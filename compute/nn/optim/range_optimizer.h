#pragma once
// The optimizer step of one range of the flat parameters, as the range's owner applies it
// (issue 14: the sharded reduction). With the range's part of the shard-ordered gradient sum
// and the global norm (clip.h, combined from every range's S_r in range order):
//   g <- g * clip_coefficient(norm, max_norm)   when that is < 1
//   AdamW (adamw.h) on the range's parameters and moments, at the step's learning rate
// Element by element these are the operations of Trainer::apply on the whole buffer, so the
// range's floats come out bitwise the same however the ranges are spread over owners.
// Holds the range's parameters, AdamW m and v (range.size() floats each) and the step count.
#include <cstdint>
#include <vector>

#include "nn/optim/adamw.h"
#include "nn/optim/ranges.h"

namespace laof::nn {

class RangeOptimizer {
 public:
  RangeOptimizer() = default;
  // params, m, v: range.size() floats each; steps: AdamW steps taken so far.
  RangeOptimizer(FlatRange range, AdamWConfig cfg, const float* params, const float* m,
                 const float* v, int64_t steps);
  // grads: range.size() floats, scaled in place.
  void step(float* grads, float norm, float max_norm, float lr);
  const FlatRange& range() const { return range_; }
  const std::vector<float>& params() const { return params_; }
  const AdamW& adam() const { return adam_; }
  int64_t steps() const { return adam_.steps(); }

 private:
  FlatRange range_;
  std::vector<float> params_;
  AdamW adam_;
};

}  // namespace laof::nn
