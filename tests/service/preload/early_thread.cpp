// LD_PRELOAD'ed into laof-coordinator / laof-worker by Cluster.SigtermExitsCleanlyWithThreads-
// StartedBeforeMain: like OpenBLAS's pthread build (pulled in through OpenCV -> libblas), its
// constructor starts a thread before main() runs, with SIGTERM and SIGINT unblocked. A program
// that only blocks the signals in main and sigwaits for them would then have the kernel deliver
// SIGTERM to this thread, where it takes its default action (exit 143, nothing logged).
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

namespace {

void* idle(void*) {
  for (;;) pause();
  return nullptr;
}

__attribute__((constructor)) void start_early_thread() {
  sigset_t s;
  sigemptyset(&s);
  sigaddset(&s, SIGTERM);
  sigaddset(&s, SIGINT);
  pthread_sigmask(SIG_UNBLOCK, &s, nullptr);  // the new thread inherits this mask
  pthread_t t;
  if (pthread_create(&t, nullptr, idle, nullptr) == 0) {
    pthread_detach(t);
    const char msg[] = "early_thread: started a thread before main\n";
    (void)!write(2, msg, sizeof msg - 1);
  }
}

}  // namespace
