#pragma once
// The text of the exception `f` throws, "" when it throws none: for tests that check what an
// error names.
#include <exception>
#include <functional>
#include <string>

namespace laof::test {

inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace laof::test
