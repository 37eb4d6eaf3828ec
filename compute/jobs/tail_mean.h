#pragma once
// The mean of a per-step metric over the last max(1, total / 10) steps of a stage: how a run's
// summary reports its final losses (final_loss, final_fdm, ..., distill_loss), the same in
// `laof train` and in the service's drivers.
//
// Steps are numbered 1..total, the number a step has once it has run (steps_done()); add() of a
// step before the tail is ignored, so a caller can feed every step, or replay logged ones.
#include <algorithm>
#include <cstdint>

namespace laof::jobs {

class TailMean {
 public:
  explicit TailMean(int64_t total) : first_(total - std::max<int64_t>(1, total / 10) + 1) {}
  void add(int64_t step, double v) {
    if (step < first_) return;
    sum_ += v;
    ++n_;
  }
  double mean() const { return n_ > 0 ? sum_ / static_cast<double>(n_) : 0.0; }

 private:
  int64_t first_;
  double sum_ = 0;
  int64_t n_ = 0;
};

}  // namespace laof::jobs
