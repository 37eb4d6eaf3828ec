// laof-coordinator --state DIR [--dds-config FILE] [--domain N] [--partition NS]
//                  [--step-timeout S] [--worker-timeout S] [--max-jobs N] [--log-level LEVEL]
//                  [--max-task-errors N] [--max-job-errors N] [--numerics-fingerprint HEX|any]
//                  [--out-root DIR]... [--admin ID]... [--bind-ids]
// `laof-coordinator --help` lists every option with its default.

#include <CLI/CLI.hpp>
#include <chrono>
#include <limits>
#include <string>

#include "coordinator/admission.h"
#include "coordinator/coordinator.h"
#include "transport/service_options.h"

int main(int argc, char** argv) {
  using namespace laof::service;
  CLI::App app("The laof coordinator: admits workers, schedules jobs over DDS and journals them.",
               "laof-coordinator");
  app.option_defaults()->always_capture_default();
  ServiceArgs sargs;
  add_service_options(app, sargs);
  CoordinatorOptions opt;
  double step_timeout_s = static_cast<double>(opt.step_timeout.count()) / 1e3;
  double worker_timeout_s = static_cast<double>(opt.worker_timeout.count()) / 1e3;
  app.add_option("--state", opt.state_dir, "journal and job state directory")
      ->type_name("DIR")
      ->required();
  app.add_option("--step-timeout", step_timeout_s,
                 "seconds before a late step's shard tasks go to the job's other workers")
      ->type_name("S");
  app.add_option("--worker-timeout", worker_timeout_s,
                 "seconds without a heartbeat before a worker is lost")
      ->type_name("S");
  app.add_option("--max-jobs", opt.max_jobs, "jobs running at once (1: one at a time in order)")
      ->type_name("N")
      ->check(CLI::Range(1, std::numeric_limits<int>::max()));
  app.add_option("--max-task-errors", opt.max_task_errors,
                 "task errors of one worker in one job before it is drained (gets no more "
                 "tasks of the job)")
      ->type_name("N")
      ->check(CLI::Range(1, std::numeric_limits<int>::max()));
  app.add_option("--max-job-errors", opt.max_job_errors,
                 "task errors in one job before it fails (it also fails when every live worker "
                 "is drained)")
      ->type_name("N")
      ->check(CLI::Range(1, std::numeric_limits<int>::max()));
  app.add_option_function<std::string>(
         "--numerics-fingerprint",
         [&opt](const std::string& v) { opt.numerics_fingerprint = parse_fingerprint_option(v); },
         "the fingerprint workers must announce to get tasks (default: this "
         "coordinator's own, computed at start; 'any' admits all)")
      ->type_name("HEX|any");
  app.add_option("--out-root", opt.out_roots,
                 "a directory job outputs (training/evaluation out_dir, dataset out_dir, flow "
                 "dataset_dir) must lie in, repeatable; a job writing elsewhere is rejected at "
                 "submission (default: none, any output directory is accepted)")
      ->type_name("DIR")
      ->allow_extra_args(false);
  app.add_option("--admin", opt.admins,
                 "a client id that may cancel any job, repeatable (others cancel only the jobs "
                 "they submitted; without DDS Security a client id is only a claim)")
      ->type_name("ID")
      ->allow_extra_args(false);
  app.add_flag("--bind-ids", opt.bind_ids,
               "count worker status, results, submissions and cancels only from writers whose "
               "partition names the id they claim (use with per-id identities: make-pki.sh "
               "--workers/--clients); without it a writer with no such partition is trusted");
  add_log_level_option(app);
  return service_main(app, argc, argv, [&] {
    opt.step_timeout = std::chrono::milliseconds(static_cast<int64_t>(step_timeout_s * 1e3));
    opt.worker_timeout = std::chrono::milliseconds(static_cast<int64_t>(worker_timeout_s * 1e3));
    Coordinator coord(sargs, opt);
    laof::sys::StopSignals stop([&coord] { coord.waitset().wake(); });
    coord.run(stop);  // the coordinator (and its participant) is deleted before returning
  });
}
