#pragma once
// SIGTERM / SIGINT handling without async-signal-unsafe work: block both signals in every
// thread (call block_stop_signals() first thing in main, before DDS starts its threads), then a
// StopSignals object runs a thread in sigwait() that sets the flag and calls on_stop (which
// typically wakes a Waitset). The program then leaves its loop and deletes its participant.
#include <atomic>
#include <functional>
#include <thread>

namespace laof::service {

void block_stop_signals();

class StopSignals {
 public:
  explicit StopSignals(std::function<void()> on_stop);
  ~StopSignals();  // stops the signal thread
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  bool stopping() const { return stop_.load(); }
  int signal() const { return signal_.load(); }
  // Requests a stop from inside the program (same effect as a signal).
  void request_stop();

 private:
  std::function<void()> on_stop_;
  std::atomic<bool> stop_{false};
  std::atomic<int> signal_{0};
  std::thread thread_;
};

}  // namespace laof::service
