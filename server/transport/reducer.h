#pragma once
// Shard-ordered reduction of one training step's micro-shard results as they arrive from
// workers in any order. The sum is, element by element,
//     total = ((s_0 + s_1) + s_2) + ... + s_{n-1}
// for grads, stats and metrics: exactly what nn::run_shards computes in one process, so the
// step is bitwise the same however the shards were spread over workers.
// The reduction runs as the shards arrive: put(s) folds shard s into the running total as
// soon as it and every lower-numbered shard are in (s_0 is copied, not added to zeros: 0 + -0
// is +0), and buffers a shard that comes before its turn until then. Shards that arrive in
// order are never buffered; reduce() only folds what is still buffered (nothing, when the
// last shard to arrive is the highest-numbered one).
#include <cstdint>
#include <vector>

#include "nn/shards.h"

namespace laof::service {

class ShardReducer {
 public:
  ShardReducer() = default;
  ShardReducer(int n_shards, int64_t n_grads, int64_t n_stats, size_t n_metrics);
  // Takes shard `s`'s result: data = grads | stats (n_grads + n_stats floats). Returns false
  // (and changes nothing) if the shard is already in or the sizes do not match.
  bool put(int s, const std::vector<float>& data, const std::vector<double>& metrics);
  bool complete() const { return have_ == n_; }
  int missing() const { return n_ - have_; }
  // Shards folded into the running total so far (0..n): shards [0, folded()) are summed.
  int folded() const { return next_; }
  // Shards held back until their turn (arrived before a lower-numbered one).
  int buffered() const { return have_ - next_; }
  // The shard-ordered sum (valid until the next reset). Requires complete().
  nn::ShardBuffers& reduce();
  void reset();  // forget all shards, keep the allocations

 private:
  void fold(const float* data, const double* metrics);
  void fold_buffered();  // folds shards next_, next_+1, ... while they are present

  int n_ = 0, have_ = 0, next_ = 0;
  int64_t n_grads_ = 0, n_stats_ = 0;
  size_t n_metrics_ = 0;
  nn::ShardBuffers total_;
  std::vector<nn::ShardBuffers> shards_;  // shards waiting for their turn
  std::vector<bool> present_;
};

}  // namespace laof::service
