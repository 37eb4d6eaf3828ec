// laof: command-line entry point. Subcommands are dispatched by name; each lives in its own file.
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "commands.h"

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  try {
    return laof::cli::dispatch(args);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "laof: error: %s\n", e.what());
    return 1;
  }
}
