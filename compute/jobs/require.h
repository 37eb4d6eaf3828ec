#pragma once
// The spec checks' one rule: a condition that does not hold throws std::invalid_argument with
// `what` (which names the field, the value and the bound).
#include <stdexcept>
#include <string>

namespace laof::jobs {

inline void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}

}  // namespace laof::jobs
