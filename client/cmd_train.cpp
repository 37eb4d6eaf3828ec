// `laof train`: not built yet (issue 5).
#include <stdexcept>

#include "commands.h"

namespace laof::cli {
int cmd_train(const Args&) {
  throw std::runtime_error("'laof train' is not built yet (issue 5)");
}
}  // namespace laof::cli
