#include "commands.h"

#include <cstdio>
#include <stdexcept>

namespace laof::cli {
namespace {
void usage() {
  std::printf(
      "usage: laof <command> [options]\n"
      "  bench nn [--quick]   learning-core benchmark (JSON lines)\n"
      "  demo                 the embedded demo (see README)\n");
}
}  // namespace

int dispatch(const std::vector<std::string>& args) {
  if (args.empty() || args[0] == "-h" || args[0] == "--help") {
    usage();
    return args.empty() ? 2 : 0;
  }
  const std::vector<std::string> rest(args.begin() + 1, args.end());
  if (args[0] == "bench") return cmd_bench(rest);
  if (args[0] == "demo") return cmd_demo(rest);
  usage();
  throw std::invalid_argument("unknown command '" + args[0] + "'");
}
}  // namespace laof::cli
