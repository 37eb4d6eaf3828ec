#include "coordinator/test_faults.h"

#include <cstdlib>
#include <stdexcept>

namespace laof::service {
namespace {

// A positive decimal integer of at most 12 digits, else -1.
int64_t positive(const std::string& s) {
  if (s.empty() || s.size() > 12) return -1;
  int64_t v = 0;
  for (char ch : s) {
    if (ch < '0' || ch > '9') return -1;
    v = v * 10 + (ch - '0');
  }
  return v > 0 ? v : -1;
}

}  // namespace

CoordinatorTestFaults parse_coordinator_test_faults(const std::string& text) {
  CoordinatorTestFaults f;
  size_t from = 0;
  while (from < text.size()) {
    size_t end = text.find(',', from);
    if (end == std::string::npos) end = text.size();
    const std::string entry = text.substr(from, end - from);
    from = end + 1;
    const size_t colon = entry.find(':');
    const std::string name = entry.substr(0, colon);
    const int64_t v = colon == std::string::npos ? -1 : positive(entry.substr(colon + 1));
    const auto bad = [&](const char* expected) {
      return std::invalid_argument(std::string(kCoordinatorFaultEnv) + "='" + text + "': entry '" +
                                   entry + "': " + expected);
    };
    if (name == "fail_send") {
      if (v < 0) throw bad("expected fail_send:N with N a positive integer");
      f.fail_send_every = v;
    } else if (name == "slow_last_result") {
      if (v < 0) throw bad("expected slow_last_result:MS with MS a positive integer");
      f.slow_last_result = std::chrono::milliseconds(v);
    } else {
      throw bad("expected fail_send:N or slow_last_result:MS");
    }
  }
  return f;
}

CoordinatorTestFaults coordinator_test_faults_from_env() {
  const char* v = std::getenv(kCoordinatorFaultEnv);
  return v ? parse_coordinator_test_faults(v) : CoordinatorTestFaults{};
}

}  // namespace laof::service
