// laof-coordinator --state DIR [--dds-config FILE] [--domain N] [--partition NS]
//                  [--step-timeout S] [--worker-timeout S] [--max-jobs N] [--log-level LEVEL]
//                  [--max-task-errors N] [--max-job-errors N] [--numerics-fingerprint HEX|any]
#include <spdlog/spdlog.h>

#include <cstdio>
#include <string>
#include <vector>

#include "coordinator/coordinator.h"
#include "service/admission.h"
#include "service/allocator.h"

int main(int argc, char** argv) {
  using namespace laof::service;
  try {
    keep_large_allocations();
    install_stop_signals();
    std::vector<std::string> args(argv + 1, argv + argc);
    ServiceArgs sargs = take_service_args(args);
    CoordinatorOptions opt;
    for (size_t i = 0; i < args.size(); ++i) {
      const std::string& a = args[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= args.size()) throw std::invalid_argument(a + " needs a value");
        return args[++i];
      };
      if (a == "--state") {
        opt.state_dir = value();
      } else if (a == "--step-timeout") {
        opt.step_timeout =
            std::chrono::milliseconds(static_cast<int64_t>(std::stod(value()) * 1e3));
      } else if (a == "--worker-timeout") {
        opt.worker_timeout =
            std::chrono::milliseconds(static_cast<int64_t>(std::stod(value()) * 1e3));
      } else if (a == "--max-task-errors") {
        opt.max_task_errors = std::stoi(value());
        if (opt.max_task_errors < 1) throw std::invalid_argument("--max-task-errors must be >= 1");
      } else if (a == "--max-job-errors") {
        opt.max_job_errors = std::stoi(value());
        if (opt.max_job_errors < 1) throw std::invalid_argument("--max-job-errors must be >= 1");
      } else if (a == "--numerics-fingerprint") {
        opt.numerics_fingerprint = parse_fingerprint_option(value());
      } else if (a == "--max-jobs") {
        opt.max_jobs = std::stoi(value());
        if (opt.max_jobs < 1) throw std::invalid_argument("--max-jobs must be >= 1");
      } else if (a == "--log-level") {
        spdlog::set_level(spdlog::level::from_str(value()));
      } else if (a == "-h" || a == "--help") {
        std::printf(
            "usage: laof-coordinator --state DIR [--dds-config FILE] [--domain N]\n"
            "         [--partition NS] [--step-timeout S] [--worker-timeout S] [--max-jobs N]\n"
            "         [--max-task-errors N] [--max-job-errors N] [--log-level L]\n"
            "         [--numerics-fingerprint HEX|any]\n"
            "--max-jobs N: jobs running at once (default 4; 1: one at a time in order)\n"
            "--max-task-errors N: task errors of one worker in one job before it is drained\n"
            "  (gets no more tasks of the job; default 3)\n"
            "--max-job-errors N: task errors in one job before it fails (default 30; it also\n"
            "  fails when every live worker is drained)\n"
            "--numerics-fingerprint HEX|any: the fingerprint workers must announce to get\n"
            "  tasks (default: this coordinator's own, computed at start; 'any' admits all)\n");
        return 0;
      } else {
        throw std::invalid_argument("unknown option '" + a + "'");
      }
    }
    if (opt.state_dir.empty()) throw std::invalid_argument("--state DIR is required");
    Coordinator coord(sargs, opt);
    StopSignals stop([&coord] { coord.waitset().wake(); });
    coord.run(stop);
    return 0;  // the coordinator (and its participant) is deleted before returning
  } catch (const std::exception& e) {
    std::fprintf(stderr, "laof-coordinator: %s\n", e.what());
    return 1;
  }
}
