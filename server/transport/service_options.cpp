#include "transport/service_options.h"

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "sys/allocator.h"
#include "sys/signals.h"
#include "transport/wire.h"

namespace laof::service {

void add_service_options(CLI::App& app, ServiceArgs& out) {
  if (const char* env = std::getenv("LAOF_PARTITION"); env != nullptr && *env != 0) out.ns = env;
  if (const char* env = std::getenv("LAOF_PUBLIC_STATUS"); env != nullptr)
    out.public_status = std::string(env) == "1";
  app.add_option("--dds-config", out.dds.config_file,
                 "Cyclone DDS XML configuration (default: CYCLONEDDS_URI or Cyclone's defaults)")
      ->type_name("FILE");
  app.add_option("--domain", out.dds.domain, "DDS domain id")
      ->type_name("N")
      ->check(CLI::Range(0, 230))
      ->capture_default_str();
  app.add_option("--partition", out.ns,
                 "partition prefix of this pool (default: $LAOF_PARTITION, else laof)")
      ->type_name("NS");
  app.add_flag("--public-status", out.public_status,
               "also publish status, results and logs in the default partition (also "
               "LAOF_PUBLIC_STATUS=1)");
  // The partition as given or from $LAOF_PARTITION (a validator would see only given values).
  app.parse_complete_callback([&out] {
    if (auto e = check_id(out.ns, "partition"); !e.empty())
      throw CLI::ValidationError("--partition", e);
  });
}

void add_log_level_option(CLI::App& app) {
  app.add_option_function<std::string>(
         "--log-level",
         [](const std::string& level) { spdlog::set_level(spdlog::level::from_str(level)); },
         "spdlog level: trace, debug, info, warn, error, critical, off (default info)")
      ->type_name("LEVEL");
}

int service_main(CLI::App& app, int argc, char** argv, const std::function<void()>& run) {
  const std::string program = app.get_name();
  try {
    sys::keep_large_allocations();
    sys::install_stop_signals();
    try {
      app.parse(argc, argv);
    } catch (const CLI::Success& e) {
      return app.exit(e);  // --help
    } catch (const CLI::ParseError& e) {
      std::fprintf(stderr, "%s: %s (%s --help lists the options)\n", program.c_str(), e.what(),
                   program.c_str());
      return 1;
    }
    run();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", program.c_str(), e.what());
    return 1;
  }
}

}  // namespace laof::service
