// laof-worker [--threads N] [--name ID] [--dds-config FILE] [--domain N] [--partition NS]
//             [--params-timeout S] [--log-level LEVEL]
// laof-worker --print-fingerprint   (prints this build's numerics fingerprint on this CPU)
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "jobs/numerics_fingerprint.h"
#include "service/allocator.h"
#include "worker.h"

int main(int argc, char** argv) {
  using namespace laof::service;
  try {
    keep_large_allocations();
    install_stop_signals();
    std::vector<std::string> args(argv + 1, argv + argc);
    ServiceArgs sargs = take_service_args(args);
    WorkerOptions opt;
    opt.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    for (size_t i = 0; i < args.size(); ++i) {
      const std::string& a = args[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= args.size()) throw std::invalid_argument(a + " needs a value");
        return args[++i];
      };
      if (a == "--threads") {
        opt.threads = std::stoi(value());
        if (opt.threads < 1 || opt.threads > 1024)
          throw std::invalid_argument("--threads must be in [1, 1024]");
      } else if (a == "--params-timeout") {
        const double sec = std::stod(value());
        if (!(sec > 0 && sec <= 86400))
          throw std::invalid_argument("--params-timeout: (0, 86400] s");
        opt.params_timeout = std::chrono::milliseconds(static_cast<int64_t>(sec * 1e3));
      } else if (a == "--print-fingerprint") {
        std::printf("%s\n", laof::jobs::numerics_fingerprint().c_str());
        return 0;
      } else if (a == "--name") {
        opt.id = value();
      } else if (a == "--log-level") {
        spdlog::set_level(spdlog::level::from_str(value()));
      } else if (a == "-h" || a == "--help") {
        std::printf(
            "usage: laof-worker [--threads N] [--name ID] [--dds-config FILE] [--domain N]\n"
            "         [--partition NS] [--params-timeout S] [--log-level L]\n"
            "       laof-worker --print-fingerprint\n"
            "--params-timeout S: drop an assignment whose parameters are not in after S s "
            "(default 60)\n"
            "--print-fingerprint: print this build's numerics fingerprint on this CPU (what the\n"
            "  worker announces; the coordinator admits only workers matching its reference)\n");
        return 0;
      } else {
        throw std::invalid_argument("unknown option '" + a + "'");
      }
    }
    if (opt.id.empty()) {
      char host[128] = {0};
      gethostname(host, sizeof host - 1);
      opt.id = std::string(host) + "-" + std::to_string(getpid());
    }
    if (auto e = check_id(opt.id, "--name"); !e.empty()) throw std::invalid_argument(e);
    Worker worker(sargs, opt);
    StopSignals stop([&worker] { worker.waitset().wake(); });
    worker.run(stop);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "laof-worker: %s\n", e.what());
    return 1;
  }
}
