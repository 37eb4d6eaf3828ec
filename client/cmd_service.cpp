// DDS client commands: not built yet (issue 6).
#include <stdexcept>

#include "commands.h"

namespace laof::cli {
int cmd_service(const std::string& name, const Args&) {
  throw std::runtime_error("'laof " + name + "' is not built yet (issue 6)");
}
}  // namespace laof::cli
