#pragma once
// Losses, each returning a scalar [1].
//   mse_loss(p, t)      mean over all elements of (p - t)^2; gradient to both if they need it
//   cross_entropy(logits [N,K], labels[N], eps)
//       q = (1 - eps) * onehot(label) + eps / K   (label smoothing as in PyTorch)
//       loss = mean_n  - sum_k q_k log softmax(logits_n)_k
//   Labels outside [0, K) are an error.
#include <vector>

#include "nn/graph.h"

namespace laof::nn {
Var mse_loss(Graph& g, Var pred, Var target);
Var cross_entropy(Graph& g, Var logits, const std::vector<int>& labels,
                  float label_smoothing = 0.f);
// Row-wise argmax of [N,K] logits (first maximum on ties).
std::vector<int> argmax_rows(const Tensor& logits);
}  // namespace laof::nn
