#include "nn/optim/clip.h"

#include <cmath>

namespace laof::nn {

float clip_grad_norm(float* grads, int64_t n, float max_norm) {
  double s = 0.0;
  for (int64_t i = 0; i < n; ++i) s += static_cast<double>(grads[i]) * grads[i];
  const float norm = static_cast<float>(std::sqrt(s));
  const float coef = max_norm / (norm + 1e-6f);
  if (coef < 1.f)
    for (int64_t i = 0; i < n; ++i) grads[i] *= coef;
  return norm;
}

}  // namespace laof::nn
