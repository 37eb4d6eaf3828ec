#include "service/reducer.h"

#include <algorithm>
#include <stdexcept>

namespace laof::service {

ShardReducer::ShardReducer(int n_shards, int64_t n_grads, int64_t n_stats, size_t n_metrics)
    : n_(n_shards),
      n_grads_(n_grads),
      n_stats_(n_stats),
      n_metrics_(n_metrics),
      shards_(static_cast<size_t>(n_shards)),
      present_(static_cast<size_t>(n_shards), false) {}

bool ShardReducer::put(int s, const std::vector<float>& data, const std::vector<double>& metrics) {
  if (s < 0 || s >= n_ || present_[static_cast<size_t>(s)]) return false;
  if (static_cast<int64_t>(data.size()) != n_grads_ + n_stats_ || metrics.size() < n_metrics_)
    return false;
  nn::ShardBuffers& b = shards_[static_cast<size_t>(s)];
  b.grads.assign(data.begin(), data.begin() + n_grads_);
  b.stats.assign(data.begin() + n_grads_, data.end());
  b.metrics.assign(metrics.begin(), metrics.begin() + static_cast<std::ptrdiff_t>(n_metrics_));
  present_[static_cast<size_t>(s)] = true;
  ++have_;
  return true;
}

nn::ShardBuffers& ShardReducer::reduce() {
  if (!complete()) throw std::logic_error("ShardReducer::reduce before all shards are in");
  nn::ShardBuffers& total = shards_[0];
  for (int s = 1; s < n_; ++s) total.accumulate(shards_[static_cast<size_t>(s)]);
  return total;
}

void ShardReducer::reset() {
  std::fill(present_.begin(), present_.end(), false);
  have_ = 0;
}

}  // namespace laof::service
