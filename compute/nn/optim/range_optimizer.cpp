#include "nn/optim/range_optimizer.h"

#include <algorithm>

#include "nn/optim/clip.h"

namespace laof::nn {

RangeOptimizer::RangeOptimizer(FlatRange range, AdamWConfig cfg, const float* params,
                               const float* m, const float* v, int64_t steps)
    : range_(range), params_(params, params + range.size()), adam_(range.size(), cfg) {
  std::copy_n(m, range.size(), adam_.m().begin());
  std::copy_n(v, range.size(), adam_.v().begin());
  adam_.set_steps(steps);
}

void RangeOptimizer::step(float* grads, float norm, float max_norm, float lr) {
  clip_scale(grads, range_.size(), clip_coefficient(norm, max_norm));
  adam_.step(params_.data(), grads, lr);
}

}  // namespace laof::nn
