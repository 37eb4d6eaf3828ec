// `laof bench env`: not built yet (issue 3).
#include <stdexcept>

#include "commands.h"

namespace laof::cli {
int bench_env(const Args&) {
  throw std::runtime_error("'laof bench env' is not built yet (issue 3)");
}
}  // namespace laof::cli
