#pragma once
// Small text helpers of the coordinator's log lines and status messages.
#include <cstdint>
#include <set>
#include <string>
#include <vector>

namespace laof::service {

inline std::string join(const std::vector<std::string>& v, const char* sep) {
  std::string r;
  for (const auto& s : v) r += (r.empty() ? "" : sep) + s;
  return r;
}

inline std::string join(const std::set<std::string>& v, const char* sep) {
  return join(std::vector<std::string>(v.begin(), v.end()), sep);
}

inline std::string join_tasks(const std::vector<int64_t>& tasks) {  // "3,4,7"
  std::string r;
  for (int64_t t : tasks) r += (r.empty() ? "" : ",") + std::to_string(t);
  return r;
}

}  // namespace laof::service
