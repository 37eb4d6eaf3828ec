// laof: command-line entry point. The subcommands and their options are declared with CLI11
// (commands.h); each lives in its own file. `laof --help`, `laof COMMAND --help` and
// `laof COMMAND SUBCOMMAND --help` list them. Exit codes: the command's, 2 for `laof` (or a
// command group) alone, 1 for bad options and errors.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <string>

#include "options.h"

namespace {

// "laof dataset generate": the commands the parse got to.
std::string chosen(const CLI::App& app) {
  std::string s = app.get_name();
  for (const CLI::App* a = &app; !a->get_subcommands().empty();) {
    a = a->get_subcommands().front();
    s += " " + a->get_name();
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("laof: latent action policies from observation with optical flow (see README)",
               "laof");
  app.option_defaults()->always_capture_default();
  laof::cli::Command run;
  try {
    laof::cli::add_commands(app, run);
    laof::cli::hide_required_defaults(app);
    app.require_subcommand(0, 1);
    app.parse(argc, argv);
    if (!run) {  // `laof` alone
      std::printf("%s", app.help().c_str());
      return 2;
    }
    return run();
  } catch (const CLI::Success& e) {
    return app.exit(e);  // --help
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "laof: error: %s (%s --help lists the options)\n", e.what(),
                 chosen(app).c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "laof: error: %s\n", e.what());
    return 1;
  }
}
