#pragma once
// Global-norm gradient clipping (torch.nn.utils.clip_grad_norm_):
//   norm = sqrt(sum_i g_i^2)  (accumulated in double, in index order: deterministic)
//   if max_norm / (norm + 1e-6) < 1:  g <- g * max_norm / (norm + 1e-6)
// Returns the norm before clipping (logged as grad_norm).
#include <cstdint>

namespace laof::nn {
float clip_grad_norm(float* grads, int64_t n, float max_norm);
}
