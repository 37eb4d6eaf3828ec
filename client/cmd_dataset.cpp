// `laof dataset`: not built yet (issue 3).
#include <stdexcept>

#include "commands.h"

namespace laof::cli {
int cmd_dataset(const Args&) {
  throw std::runtime_error("'laof dataset' is not built yet (issue 3)");
}
}  // namespace laof::cli
