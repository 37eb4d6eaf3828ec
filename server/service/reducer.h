#pragma once
// Shard-ordered reduction of one training step's micro-shard results as they arrive from
// workers in any order. reduce() computes, element by element,
//     total = ((s_0 + s_1) + s_2) + ... + s_{n-1}
// for grads, stats and metrics: exactly what nn::run_shards computes in one process, so the
// step is bitwise the same however the shards were spread over workers.
#include <cstdint>
#include <vector>

#include "nn/shards.h"

namespace laof::service {

class ShardReducer {
 public:
  ShardReducer() = default;
  ShardReducer(int n_shards, int64_t n_grads, int64_t n_stats, size_t n_metrics);
  // Stores shard `s`'s result: data = grads | stats (n_grads + n_stats floats). Returns false
  // (and changes nothing) if the shard is already in or the sizes do not match.
  bool put(int s, const std::vector<float>& data, const std::vector<double>& metrics);
  bool complete() const { return have_ == n_; }
  int missing() const { return n_ - have_; }
  // The shard-ordered sum (valid until the next reset). Requires complete().
  nn::ShardBuffers& reduce();
  void reset();  // forget all shards, keep the allocations

 private:
  int n_ = 0, have_ = 0;
  int64_t n_grads_ = 0, n_stats_ = 0;
  size_t n_metrics_ = 0;
  std::vector<nn::ShardBuffers> shards_;
  std::vector<bool> present_;
};

}  // namespace laof::service
