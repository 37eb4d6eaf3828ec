#pragma once
#include <string>
#include <vector>

namespace laof::cli {
// Runs `laof <args...>`; returns the process exit code. Throws on errors with context.
int dispatch(const std::vector<std::string>& args);
int cmd_bench(const std::vector<std::string>& args);
int cmd_demo(const std::vector<std::string>& args);
}  // namespace laof::cli
