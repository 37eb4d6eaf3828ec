#include "nn/optim/adamw.h"

#include <cmath>

namespace laof::nn {

AdamW::AdamW(int64_t size, AdamWConfig cfg)
    : cfg_(cfg), m_(static_cast<size_t>(size), 0.f), v_(static_cast<size_t>(size), 0.f) {}

void AdamW::step(float* params, const float* grads, float lr) {
  ++t_;
  const float b1 = cfg_.beta1, b2 = cfg_.beta2;
  const float bc1 =
      1.f - static_cast<float>(std::pow(static_cast<double>(b1), static_cast<double>(t_)));
  const float bc2 =
      1.f - static_cast<float>(std::pow(static_cast<double>(b2), static_cast<double>(t_)));
  const float step_size = lr / bc1;
  const float bc2_sqrt = std::sqrt(bc2);
  const float decay = 1.f - lr * cfg_.weight_decay;
  float* m = m_.data();
  float* v = v_.data();
  for (size_t i = 0, n = m_.size(); i < n; ++i) {
    const float g = grads[i];
    params[i] *= decay;
    m[i] = b1 * m[i] + (1.f - b1) * g;
    v[i] = b2 * v[i] + (1.f - b2) * g * g;
    params[i] -= step_size * m[i] / (std::sqrt(v[i]) / bc2_sqrt + cfg_.eps);
  }
}

}  // namespace laof::nn
