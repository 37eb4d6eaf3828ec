#include "commands.h"

#include <CLI/CLI.hpp>

namespace laof::cli {

void add_commands(CLI::App& laof, Command& run) {
  add_demo(laof, run);
  add_bench(laof, run);
  add_dataset(laof, run);
  add_flow(laof, run);
  add_train(laof, run);
  add_cca(laof, run);
  add_report(laof, run);
  add_features(laof, run);
  add_service_commands(laof, run);
}

}  // namespace laof::cli
