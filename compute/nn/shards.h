#pragma once
// Micro-shard data parallelism.
//
// A training step's batch is split into a fixed number of micro-shards. Each shard's gradient
// (and statistics, and scalar metrics) is computed single-threaded into its own zeroed
// buffers; the results are then summed in shard order:
//     total = ((s_0 + s_1) + s_2) + ... + s_{n-1}        (float, element by element)
// so the sum is bitwise the same whatever the number of threads, or of workers in the
// distributed service, that computed the shards. Each shard scales its loss by its share of
// the batch, so `total.grads` is the gradient of the batch-mean loss.
#include <functional>
#include <vector>

#include "nn/params.h"

namespace laof::nn {

struct ShardBuffers {
  std::vector<float> grads;     // layout store.params
  std::vector<float> stats;     // layout store.stats
  std::vector<double> metrics;  // method-defined scalars (already weighted by batch share)

  static ShardBuffers zeros(const ParamStore& store, size_t n_metrics);
  // Resizes to the store's layout and sets everything to zero, reusing the allocation.
  void reset(const ParamStore& store, size_t n_metrics);
  // this += other, element by element (metrics too). Sizes must match.
  void accumulate(const ShardBuffers& other);
};

using ShardWork = std::function<void(int shard, ShardBuffers& out)>;

// Runs work for shards [0, n_shards) on min(threads, n_shards) threads, each into its own
// zeroed buffer, and returns the sum in shard order. `scratch` holds the per-shard buffers and
// is reused across calls (no page faults for the multi-MiB gradient buffers after the first
// step); the returned sum is scratch[0]. The first exception thrown by any shard is rethrown
// after all threads have joined.
ShardBuffers& run_shards(const ParamStore& store, int n_shards, int threads, size_t n_metrics,
                         const ShardWork& work, std::vector<ShardBuffers>& scratch);

}  // namespace laof::nn
