#include "nn/shards.h"

#include <stdexcept>

#include "nn/parallel.h"

namespace laof::nn {

ShardBuffers ShardBuffers::zeros(const ParamStore& store, size_t n_metrics) {
  ShardBuffers b;
  b.grads.assign(static_cast<size_t>(store.params.total()), 0.f);
  b.stats.assign(static_cast<size_t>(store.stats.total()), 0.f);
  b.metrics.assign(n_metrics, 0.0);
  return b;
}

void ShardBuffers::accumulate(const ShardBuffers& o) {
  if (o.grads.size() != grads.size() || o.stats.size() != stats.size() ||
      o.metrics.size() != metrics.size())
    throw std::invalid_argument("ShardBuffers::accumulate: buffer sizes differ");
  for (size_t i = 0; i < grads.size(); ++i) grads[i] += o.grads[i];
  for (size_t i = 0; i < stats.size(); ++i) stats[i] += o.stats[i];
  for (size_t i = 0; i < metrics.size(); ++i) metrics[i] += o.metrics[i];
}

void ShardBuffers::reset(const ParamStore& store, size_t n_metrics) {
  grads.assign(static_cast<size_t>(store.params.total()), 0.f);
  stats.assign(static_cast<size_t>(store.stats.total()), 0.f);
  metrics.assign(n_metrics, 0.0);
}

ShardBuffers& run_shards(const ParamStore& store, int n_shards, int threads, size_t n_metrics,
                         const ShardWork& work, std::vector<ShardBuffers>& scratch) {
  if (n_shards <= 0) throw std::invalid_argument("run_shards: n_shards must be positive");
  if (scratch.size() < static_cast<size_t>(n_shards)) scratch.resize(static_cast<size_t>(n_shards));
  parallel_for(n_shards, threads, [&](int s) {
    ShardBuffers& b = scratch[static_cast<size_t>(s)];
    b.reset(store, n_metrics);
    work(s, b);
  });
  // Shard-ordered sum, split by element range over the threads: each element still sees
  // ((s0 + s1) + s2) + ..., so the result does not depend on the thread count.
  ShardBuffers& total = scratch[0];
  const int64_t n = static_cast<int64_t>(total.grads.size());
  const int chunks = std::max(1, std::min(threads, 16));
  parallel_for(chunks, threads, [&](int c) {
    const int64_t lo = n * c / chunks, hi = n * (c + 1) / chunks;
    for (int s = 1; s < n_shards; ++s) {
      const float* src = scratch[static_cast<size_t>(s)].grads.data();
      float* dst = total.grads.data();
      for (int64_t i = lo; i < hi; ++i) dst[i] += src[i];
    }
  });
  for (int s = 1; s < n_shards; ++s) {
    const ShardBuffers& b = scratch[static_cast<size_t>(s)];
    for (size_t i = 0; i < total.stats.size(); ++i) total.stats[i] += b.stats[i];
    for (size_t i = 0; i < total.metrics.size(); ++i) total.metrics[i] += b.metrics[i];
  }
  return total;
}

}  // namespace laof::nn
