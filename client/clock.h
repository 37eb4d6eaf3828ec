#pragma once
// The commands' wall clock: seconds since a time point of the steady clock.
#include <chrono>

namespace laof::cli {

using Clock = std::chrono::steady_clock;

inline double since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

}  // namespace laof::cli
