#pragma once
// Current rates over a sliding time window (issue 14 "monitoring a pool"): what a worker does
// per second now (shards, bytes), and a job's current samples per second -- not the average
// since it started, which hides a pool that slowed down or stalled.
//
// Each event is an amount (samples, shards, bytes) finished at a time t, optionally with a
// duration (a shard's compute time). Over the window (now - window, now]:
//   per_second(now)    = sum of the amounts of the events in it / span,
//                        span = min(window, now - start): a meter younger than its window
//                        divides by its age, so the first steps do not read as slow;
//   mean_duration(now) = mean of the durations of the events in it (0 when there are none).
// Only the given times count (no clock is read), so the arithmetic is deterministic. Times are
// milliseconds on one monotonic clock; an event earlier than the latest one is taken as at the
// latest. A stalled meter decays to 0 once the window has passed.
#include <cstdint>
#include <deque>

namespace laof::io {

// The window of the service's current rates (worker status and job status).
inline constexpr int64_t kRateWindowMs = 30000;

class RateWindow {
 public:
  // window_ms > 0; start_ms: when counting began. Throws std::invalid_argument otherwise.
  explicit RateWindow(int64_t start_ms = 0, int64_t window_ms = kRateWindowMs);
  void add(int64_t t_ms, double amount, double duration = 0.0);
  double per_second(int64_t now_ms) const;
  double mean_duration(int64_t now_ms) const;
  double total() const { return total_; }  // every amount since the start

 private:
  struct Event {
    int64_t t;
    double amount, duration;
  };
  void prune(int64_t now_ms);
  int64_t start_, window_, latest_;
  double total_ = 0.0;
  std::deque<Event> events_;
};

}  // namespace laof::io
