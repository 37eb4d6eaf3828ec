#pragma once
// Global-norm gradient clipping (torch.nn.utils.clip_grad_norm_), over a flat gradient cut
// into `ranges` fixed ranges (nn/optim/ranges.h; 1: the whole buffer):
//   S_r  = sum_{i in range r} g_i^2      (double, in index order)
//   norm = sqrt(((S_0 + S_1) + S_2) + ... + S_{R-1})   (double, in range order; then float)
//   coef = max_norm / (norm + 1e-6);  if coef < 1:  g <- g * coef
// Returns the norm before clipping (logged as grad_norm). With one range this is the plain
// index-order sum; with R ranges each range's owner computes its S_r alone and any split of
// the ranges over owners gives the same bits (issue 14: the sharded reduction).
#include <cstdint>
#include <vector>

namespace laof::nn {

float clip_grad_norm(float* grads, int64_t n, float max_norm, int ranges = 1);

// The pieces, for a range's owner: its S_r, the norm of all ranges' sums (in range order),
// the coefficient, and the in-place scaling (a no-op when coef >= 1).
double sum_squares(const float* g, int64_t n);
float norm_from_sums(const std::vector<double>& sums);
float clip_coefficient(float norm, float max_norm);
void clip_scale(float* g, int64_t n, float coef);

}  // namespace laof::nn
