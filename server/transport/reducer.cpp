#include "transport/reducer.h"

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
  present_[static_cast<size_t>(s)] = true;
  ++have_;
  if (s == next_) {  // its turn: straight into the total
    fold(data.data(), metrics.data());
    fold_buffered();
    return true;
  }
  nn::ShardBuffers& b = shards_[static_cast<size_t>(s)];
  b.grads.assign(data.begin(), data.begin() + n_grads_);
  b.stats.assign(data.begin() + n_grads_, data.end());
  b.metrics.assign(metrics.begin(), metrics.begin() + static_cast<std::ptrdiff_t>(n_metrics_));
  return true;
}

// total (+)= shard next_, element by element in the order ShardBuffers::accumulate uses.
void ShardReducer::fold(const float* data, const double* metrics) {
  const auto ng = static_cast<size_t>(n_grads_), ns = static_cast<size_t>(n_stats_);
  if (next_ == 0) {
    total_.grads.assign(data, data + ng);
    total_.stats.assign(data + ng, data + ng + ns);
    total_.metrics.assign(metrics, metrics + n_metrics_);
  } else {
    float* g = total_.grads.data();
    for (size_t i = 0; i < ng; ++i) g[i] += data[i];
    float* st = total_.stats.data();
    for (size_t i = 0; i < ns; ++i) st[i] += data[ng + i];
    double* m = total_.metrics.data();
    for (size_t i = 0; i < n_metrics_; ++i) m[i] += metrics[i];
  }
  ++next_;
}

// (Shard 0 is never buffered: nothing comes before its turn.)
void ShardReducer::fold_buffered() {
  while (next_ < n_ && present_[static_cast<size_t>(next_)]) {
    total_.accumulate(shards_[static_cast<size_t>(next_)]);
    ++next_;
  }
}

nn::ShardBuffers& ShardReducer::reduce() {
  if (!complete()) throw std::logic_error("ShardReducer::reduce before all shards are in");
  fold_buffered();  // (a no-op: put() folds whatever is due)
  return total_;
}

void ShardReducer::reset() {
  std::fill(present_.begin(), present_.end(), false);
  have_ = 0;
  next_ = 0;
}

}  // namespace laof::service
