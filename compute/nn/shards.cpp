#include "nn/shards.h"

#include <atomic>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <thread>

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

ShardBuffers run_shards(const ParamStore& store, int n_shards, int threads, size_t n_metrics,
                        const ShardWork& work) {
  if (n_shards <= 0) throw std::invalid_argument("run_shards: n_shards must be positive");
  std::vector<ShardBuffers> out(static_cast<size_t>(n_shards));
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mu;
  auto loop = [&] {
    for (int s = next++; s < n_shards; s = next++) {
      try {
        out[static_cast<size_t>(s)] = ShardBuffers::zeros(store, n_metrics);
        work(s, out[static_cast<size_t>(s)]);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mu);
        if (!error) error = std::current_exception();
      }
    }
  };
  const int t = std::max(1, std::min(threads, n_shards));
  std::vector<std::thread> pool;
  for (int i = 1; i < t; ++i) pool.emplace_back(loop);
  loop();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
  ShardBuffers total = std::move(out[0]);
  for (int s = 1; s < n_shards; ++s) total.accumulate(out[static_cast<size_t>(s)]);
  return total;
}

}  // namespace laof::nn
