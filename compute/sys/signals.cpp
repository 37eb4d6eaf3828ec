#include "sys/signals.h"

#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <string>

namespace laof::sys {
namespace {

// The self-pipe: [0] read by the StopSignals thread, [1] written by the handler. Set once by
// install_stop_signals(); the handler reads only these ints.
int g_pipe[2] = {-1, -1};
constexpr unsigned char kQuit = 0;  // written by ~StopSignals to end its thread

sigset_t stop_set() {
  sigset_t s;
  sigemptyset(&s);
  sigaddset(&s, SIGTERM);
  sigaddset(&s, SIGINT);
  return s;
}

extern "C" void on_stop_signal(int sig) {
  const int saved = errno;
  const unsigned char b = static_cast<unsigned char>(sig);
  if (g_pipe[1] >= 0) (void)!::write(g_pipe[1], &b, 1);  // full pipe: a stop is pending anyway
  errno = saved;
}

std::runtime_error sys_error(const std::string& what) {
  return std::runtime_error("stop signals: " + what + ": " + std::strerror(errno));
}

}  // namespace

void install_stop_signals() {
  if (g_pipe[0] < 0) {
    int p[2];
    if (::pipe2(p, O_CLOEXEC | O_NONBLOCK) != 0) throw sys_error("pipe2");
    g_pipe[0] = p[0];
    g_pipe[1] = p[1];
  }
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigfillset(&sa.sa_mask);  // nothing else interrupts the handler
  sa.sa_flags = SA_RESTART;
  for (int sig : {SIGTERM, SIGINT})
    if (::sigaction(sig, &sa, nullptr) != 0) throw sys_error("sigaction");
  const sigset_t s = stop_set();
  if (pthread_sigmask(SIG_BLOCK, &s, nullptr) != 0)
    throw std::runtime_error("stop signals: pthread_sigmask failed");
}

StopSignals::StopSignals(std::function<void()> on_stop) : on_stop_(std::move(on_stop)) {
  if (g_pipe[0] < 0) install_stop_signals();
  thread_ = std::thread([this] {
    const sigset_t s = stop_set();
    pthread_sigmask(SIG_UNBLOCK, &s, nullptr);  // one thread of ours always takes them
    for (;;) {
      pollfd pfd{g_pipe[0], POLLIN, 0};
      if (::poll(&pfd, 1, -1) < 0) continue;  // EINTR: the handler ran on this thread
      unsigned char b = 0;
      while (::read(g_pipe[0], &b, 1) == 1) {
        if (b == kQuit) return;
        if (!stop_) {
          signal_ = b;
          request_stop();
        }
      }
    }
  });
}

StopSignals::~StopSignals() {
  const unsigned char b = kQuit;
  while (::write(g_pipe[1], &b, 1) < 0 && errno == EINTR) {
  }
  thread_.join();
  // Later signals still go to the pipe (and wait there): the program is on its way out.
}

void StopSignals::request_stop() {
  stop_ = true;
  if (on_stop_) on_stop_();
}

}  // namespace laof::sys
