#pragma once
// PPO's loss on one (micro-)batch (Schulman et al. 2017, "clipped surrogate objective"), as one
// scalar [1], fused so that its gradient is exact and cheap:
//   logits [N,A], value [N,1]; per row n: the action taken a_n, its log-probability under the
//   policy that acted l_n, the advantage A_n and the return R_n (PpoTargets)
//   p = softmax(logits_n)   logp = log p[a_n]   r = exp(logp - l_n)
//   pg_n = -min(r A_n, clip(r, 1 - eps, 1 + eps) A_n)
//   vf_n = 0.5 (v_n - R_n)^2
//   H_n  = -sum_j p_j log p_j
//   loss = mean_n (pg_n + vf_coef vf_n - ent_coef H_n)
// Gradients: d pg_n / d logp = -r A_n where the unclipped term is the minimum (r A_n <=
// clip(r) A_n), else 0; d logp / d logits_j = [j == a_n] - p_j; d H_n / d logits_j =
// -p_j (log p_j + H_n); d vf_n / d v_n = v_n - R_n. No value clipping.
#include <vector>

#include "nn/graph.h"

namespace laof::nn {

struct PpoTargets {
  std::vector<int> actions;                          // [N] in [0, A)
  std::vector<float> old_logp, advantages, returns;  // [N] each
};

struct PpoLossConfig {
  float clip = 0.2f;
  float vf_coef = 0.5f;
  float ent_coef = 0.01f;
};

// Means over the batch (for logs): the three terms, approx KL mean(l - logp), and the share of
// rows whose ratio left [1 - eps, 1 + eps].
struct PpoLossStats {
  double policy = 0, value = 0, entropy = 0, approx_kl = 0, clip_fraction = 0;
};

// Throws std::invalid_argument on mismatched shapes or an action outside [0, A).
Var ppo_loss(Graph& g, Var logits, Var value, const PpoTargets& t, const PpoLossConfig& c,
             PpoLossStats* stats = nullptr);

// log softmax of each row of logits [N,A] (in double, rounded to float): [N*A] row-major.
std::vector<float> log_softmax_rows(const Tensor& logits);

}  // namespace laof::nn
