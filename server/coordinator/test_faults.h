#pragma once
// Test-only fault injection in the coordinator (issue 14: the fault soak and the cluster tests),
// in the style of the worker's LAOF_TEST_FAULT (workers/worker.h). Read once at start from the
// environment variable LAOF_TEST_COORDINATOR_FAULT, a comma-separated list of
//   fail_send:N          every N-th assignment the coordinator sends (over all workers and
//                        jobs) fails with an exception before anything is written: a dispatch
//                        failure, as a DDS write that times out would give (the worker is
//                        lost and its tasks go elsewhere; it rejoins with its next heartbeat)
//   slow_last_result:MS  handling the result chunk that completes a batch (a step's last
//                        shard result) sleeps MS milliseconds first: a coordinator busy with a
//                        large model's reduction and parameter sends (commit 3426589)
// Unset or empty: no fault (the default; training behaviour never changes). The coordinator
// logs a warning naming the faults when any is active. Malformed text throws, naming the
// variable and the entry.
#include <chrono>
#include <cstdint>
#include <string>

namespace laof::service {

inline constexpr const char kCoordinatorFaultEnv[] = "LAOF_TEST_COORDINATOR_FAULT";

struct CoordinatorTestFaults {
  int64_t fail_send_every = 0;  // 0: off
  std::chrono::milliseconds slow_last_result{0};
  bool any() const { return fail_send_every > 0 || slow_last_result.count() > 0; }
};

CoordinatorTestFaults parse_coordinator_test_faults(const std::string& text);
CoordinatorTestFaults coordinator_test_faults_from_env();

}  // namespace laof::service
