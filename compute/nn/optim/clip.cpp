#include "nn/optim/clip.h"

#include <cmath>

#include "nn/optim/ranges.h"

namespace laof::nn {

double sum_squares(const float* g, int64_t n) {
  double s = 0.0;
  for (int64_t i = 0; i < n; ++i) s += static_cast<double>(g[i]) * g[i];
  return s;
}

float norm_from_sums(const std::vector<double>& sums) {
  double s = 0.0;
  for (double x : sums) s += x;
  return static_cast<float>(std::sqrt(s));
}

float clip_coefficient(float norm, float max_norm) {
  return max_norm / (norm + 1e-6f);
}

void clip_scale(float* g, int64_t n, float coef) {
  if (coef < 1.f)
    for (int64_t i = 0; i < n; ++i) g[i] *= coef;
}

float clip_grad_norm(float* grads, int64_t n, float max_norm, int ranges) {
  std::vector<double> sums;
  if (ranges <= 1) {
    sums.push_back(sum_squares(grads, n));
  } else {
    for (const FlatRange& r : flat_ranges(n, ranges))
      sums.push_back(sum_squares(grads + r.begin, r.size()));
  }
  const float norm = norm_from_sums(sums);
  clip_scale(grads, n, clip_coefficient(norm, max_norm));
  return norm;
}

}  // namespace laof::nn
