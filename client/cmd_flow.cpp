// `laof flow`: not built yet (issue 4).
#include <stdexcept>

#include "commands.h"

namespace laof::cli {
int cmd_flow(const Args&) {
  throw std::runtime_error("'laof flow' is not built yet (issue 4)");
}
}  // namespace laof::cli
