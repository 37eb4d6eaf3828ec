#pragma once
// A coordinator and workers started by a test on loopback (deploy/dds/loopback.xml), on a
// domain and partition of the test's own; every process is killed when the Cluster goes.
#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "common/service_checks.h"
#include "laof/job.pb.h"
#include "sys/process.h"
#include "transport/client_session.h"

namespace laof::service::testing {

struct CliResult {
  int rc = -1;
  std::string out;
};

class Cluster {
 public:
  Cluster();
  ~Cluster();
  std::vector<std::string> dds_args() const;
  // `env`: "NAME=value" entries added to the process's environment.
  void start_coordinator(const std::vector<std::string>& extra = {},
                         const std::vector<std::string>& env = {});
  void start_worker(const std::string& name, int threads = 2,
                    const std::vector<std::string>& env = {},
                    const std::vector<std::string>& extra = {});
  sys::Child& coordinator() { return coordinator_; }
  sys::Child& worker(const std::string& name) { return workers_.at(name); }
  // Runs `laof <args> <dds args>`; stdout+stderr in out.
  CliResult cli(const std::vector<std::string>& args,
                std::chrono::seconds timeout = std::chrono::seconds(60));
  // Submits jobs/<file> with overrides; returns the job id (fails the test otherwise).
  std::string submit(const std::string& file, const std::vector<std::string>& overrides);
  // Polls the job's status until pred(status) or the deadline; returns the last status seen.
  JobStatusMsg wait_job(const std::string& job,
                        const std::function<bool(const JobStatusMsg&)>& pred,
                        std::chrono::seconds deadline);
  JobStatusMsg wait_done(const std::string& job,
                         std::chrono::seconds deadline = std::chrono::seconds(120));
  // Waits until n workers announce themselves, plus a moment for the coordinator to match
  // their partitions (a job submitted at once would otherwise go to the first one only).
  void wait_workers(size_t n, std::chrono::seconds deadline = std::chrono::seconds(20));
  // Waits until process `name`'s log contains `text` (a test failure after `deadline`).
  void wait_log(const std::string& name, const std::string& text,
                std::chrono::seconds deadline = std::chrono::seconds(20)) const;
  // `laof results JOB --json`'s params_sha256.
  std::string result_sha(const std::string& job);
  ClientSession& session();
  const std::string& dir() const { return dir_; }
  std::string log(const std::string& name) const;  // a process's log so far

 private:
  int domain_;
  std::string ns_, dir_;
  sys::Child coordinator_;
  int coordinator_starts_ = 0;
  std::map<std::string, sys::Child> workers_;
  std::unique_ptr<ClientSession> session_;
};

// tests/service/jobs/FILE, and its spec with `overrides` applied.
std::string jobs_file(const std::string& file);
proto::JobSpec load_job(const std::string& file, const std::vector<std::string>& overrides);
// A wait_job predicate: the job has done n steps (tasks, iterations), or has ended.
std::function<bool(const JobStatusMsg&)> at_least(int64_t n);

using laof::testutil::json_field;  // tests/common/service_checks.h
using laof::testutil::reference_sha;

}  // namespace laof::service::testing
