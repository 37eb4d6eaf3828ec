#pragma once
// SIGTERM / SIGINT handling that holds whatever threads the process has. A library may start
// threads before main (OpenBLAS's pthread build does, pulled in through OpenCV -> libblas) with
// the signals unblocked, and the kernel delivers a process-directed signal to any thread that
// does not block it; blocking the signals in main and sigwaiting for them in one thread is
// therefore not enough (the signal takes its default action in the library's thread).
//
// install_stop_signals() (first thing in main) installs one process-wide sigaction handler for
// both signals, so the handler runs whichever thread is picked. The handler only write()s the
// signal number to a self-pipe (async-signal-safe, errno preserved). A StopSignals object runs
// a thread that reads the pipe (with both signals unblocked, so there is always a thread that
// can take them), sets the flag and calls on_stop (which typically wakes a Waitset). The
// program then leaves its loop and deletes its participant. A signal that arrives before the
// StopSignals object exists waits in the pipe.
#include <atomic>
#include <functional>
#include <thread>

namespace laof::sys {

// Installs the handlers and also blocks both signals in the calling thread, so threads it
// starts afterwards (DDS's, ours) are not interrupted by them; throws on failure.
void install_stop_signals();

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

}  // namespace laof::sys
