#pragma once
// The one thread fan-out of the compute libraries: body(i) for every i in [0, n) on
// min(threads, n) threads (the caller's among them), items handed out in order as threads
// free up. The first exception thrown by any body is rethrown in the caller after every
// thread has joined (a throw on a worker thread never reaches std::terminate); the other
// items still run. Results that must not depend on the thread count must not depend on which
// thread ran an item: index per-item state by i, never by thread.
#include <functional>

namespace laof::nn {

void parallel_for(int n, int threads, const std::function<void(int)>& body);

}  // namespace laof::nn
