#include "service/signals.h"

#include <pthread.h>
#include <signal.h>

#include <stdexcept>

namespace laof::service {
namespace {
sigset_t stop_set() {
  sigset_t s;
  sigemptyset(&s);
  sigaddset(&s, SIGTERM);
  sigaddset(&s, SIGINT);
  sigaddset(&s, SIGUSR2);  // used internally to end the signal thread
  return s;
}
}  // namespace

void block_stop_signals() {
  const sigset_t s = stop_set();
  if (pthread_sigmask(SIG_BLOCK, &s, nullptr) != 0)
    throw std::runtime_error("pthread_sigmask failed");
}

StopSignals::StopSignals(std::function<void()> on_stop) : on_stop_(std::move(on_stop)) {
  thread_ = std::thread([this] {
    const sigset_t s = stop_set();
    for (;;) {
      int sig = 0;
      if (sigwait(&s, &sig) != 0) continue;
      if (sig == SIGUSR2) return;
      signal_ = sig;
      request_stop();
    }
  });
}

StopSignals::~StopSignals() {
  pthread_kill(thread_.native_handle(), SIGUSR2);
  thread_.join();
}

void StopSignals::request_stop() {
  stop_ = true;
  if (on_stop_) on_stop_();
}

}  // namespace laof::service
