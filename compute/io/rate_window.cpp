#include "io/rate_window.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace laof::io {

RateWindow::RateWindow(int64_t start_ms, int64_t window_ms)
    : start_(start_ms), window_(window_ms), latest_(start_ms) {
  if (window_ms <= 0)
    throw std::invalid_argument("rate window of " + std::to_string(window_ms) + " ms");
}

void RateWindow::add(int64_t t_ms, double amount, double duration) {
  latest_ = std::max(latest_, t_ms);
  events_.push_back({latest_, amount, duration});
  total_ += amount;
  prune(latest_);
}

void RateWindow::prune(int64_t now_ms) {
  while (!events_.empty() && events_.front().t <= now_ms - window_) events_.pop_front();
}

double RateWindow::per_second(int64_t now_ms) const {
  const int64_t span = std::min(window_, now_ms - start_);
  if (span <= 0) return 0.0;
  double sum = 0.0;
  for (const Event& e : events_)
    if (e.t > now_ms - window_ && e.t <= now_ms) sum += e.amount;
  return sum * 1000.0 / static_cast<double>(span);
}

double RateWindow::mean_duration(int64_t now_ms) const {
  double sum = 0.0;
  int64_t n = 0;
  for (const Event& e : events_)
    if (e.t > now_ms - window_ && e.t <= now_ms) {
      sum += e.duration;
      ++n;
    }
  return n == 0 ? 0.0 : sum / static_cast<double>(n);
}

}  // namespace laof::io
