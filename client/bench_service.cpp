// `laof bench service`: not built yet (issue 6).
#include <stdexcept>

#include "commands.h"

namespace laof::cli {
int bench_service(const Args&) {
  throw std::runtime_error("'laof bench service' is not built yet (issue 6)");
}
}  // namespace laof::cli
