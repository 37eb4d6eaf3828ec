#pragma once
// The command-line options every DDS program shares (laof's client commands, laof-coordinator,
// laof-worker, the security tests' rogue), declared once for CLI11, and the skeleton of the two
// service programs' main().
//   --dds-config FILE   Cyclone XML (empty: CYCLONEDDS_URI or Cyclone's defaults)
//   --domain N          DDS domain id, 0..230 (default 0)
//   --partition NS      the pool's partition prefix (default $LAOF_PARTITION, else "laof";
//                       checked as an id, wire.h check_id)
//   --public-status     also publish status, results and logs in the default partition (also
//                       set by LAOF_PUBLIC_STATUS=1; topics.h)
#include <functional>

#include "transport/topics.h"

namespace CLI {
class App;
}

namespace laof::service {

// Adds the options above to `app`, writing into `out` when parsed. `out` takes its environment
// defaults here, so it must outlive the parse.
void add_service_options(CLI::App& app, ServiceArgs& out);

// --log-level LEVEL of the coordinator and the workers: spdlog's level (names spdlog does not
// know turn logging off, as spdlog::level::from_str does).
void add_log_level_option(CLI::App& app);

// main() of laof-coordinator and laof-worker: keeps large allocations, installs the stop-signal
// handlers, parses argv with `app` (whose options add_options registered, the shared ones
// included), then calls run(). Prints help (exit 0), or "<program>: <error>" (exit 1) for bad
// options and for exceptions out of run().
int service_main(CLI::App& app, int argc, char** argv, const std::function<void()>& run);

}  // namespace laof::service
