// laof-worker [--threads N] [--name ID] [--dds-config FILE] [--domain N] [--partition NS]
//             [--params-timeout S] [--log-level LEVEL]
// laof-worker --print-fingerprint   (prints this build's numerics fingerprint on this CPU)
// `laof-worker --help` lists every option with its default.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>

#include "jobs/numerics_fingerprint.h"
#include "transport/service_options.h"
#include "transport/wire.h"
#include "worker.h"

int main(int argc, char** argv) {
  using namespace laof::service;
  CLI::App app("A laof worker: takes tasks from the coordinator over DDS and runs them.",
               "laof-worker");
  app.option_defaults()->always_capture_default();
  ServiceArgs sargs;
  add_service_options(app, sargs);
  WorkerOptions opt;
  opt.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  double params_timeout_s = static_cast<double>(opt.params_timeout.count()) / 1e3;
  bool print_fingerprint = false;
  app.add_option("--threads", opt.threads, "compute threads (default: the CPU count)")
      ->type_name("N")
      ->check(CLI::Range(1, 1024));
  app.add_option("--name", opt.id, "worker id (default: HOST-PID)")->type_name("ID");
  app.add_option("--params-timeout", params_timeout_s,
                 "drop an assignment whose parameters are not in after S seconds")
      ->type_name("S")
      ->check(CLI::Validator(
          [](std::string& v) {
            double sec = 0;
            const bool ok = CLI::detail::lexical_cast(v, sec) && sec > 0 && sec <= 86400;
            return ok ? std::string() : "'" + v + "' is not in (0, 86400] s";
          },
          "(0, 86400]"));
  app.add_flag("--print-fingerprint", print_fingerprint,
               "print this build's numerics fingerprint on this CPU (what the worker announces; "
               "the coordinator admits only workers matching its reference) and exit");
  add_log_level_option(app);
  return service_main(app, argc, argv, [&] {
    if (print_fingerprint) {
      std::printf("%s\n", laof::jobs::numerics_fingerprint().c_str());
      return;
    }
    opt.params_timeout = std::chrono::milliseconds(static_cast<int64_t>(params_timeout_s * 1e3));
    if (opt.id.empty()) {
      char host[128] = {0};
      gethostname(host, sizeof host - 1);
      opt.id = std::string(host) + "-" + std::to_string(getpid());
    }
    if (auto e = check_id(opt.id, "--name"); !e.empty()) throw std::invalid_argument(e);
    Worker worker(sargs, opt);
    laof::sys::StopSignals stop([&worker] { worker.waitset().wake(); });
    worker.run(stop);
  });
}
