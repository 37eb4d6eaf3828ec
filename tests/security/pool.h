#pragma once
// A laof pool started by a test on loopback, with DDS Security (deploy/security/make-pki.sh,
// one identity per role) or without it, on a domain and partition of the test's own. Every
// process it starts is killed when the Pool goes.
#include <gtest/gtest.h>

#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "common/service_checks.h"
#include "sys/process.h"
#include "transport/client_session.h"

namespace laof::security_testing {

struct CliRun {
  int rc = -1;
  std::string out;
};

// The PKI of this test binary: made once (make-pki.sh --extra-ca rogue) in a temp folder.
// config(role): "coordinator", "worker", "client" (the pool's identities), "worker-w1",
// "worker-w2", "client-alice", "client-bob" (per-id identities, make-pki.sh --workers /
// --clients), "rogue" (an identity from an unrelated CA) or "plain" (deploy/dds/loopback.xml,
// no security).
std::string config(const std::string& role);

class Pool {
 public:
  explicit Pool(bool secure);
  ~Pool();
  // DDS options for a process with the given role's configuration.
  std::vector<std::string> dds_args(const std::string& role) const;
  void start_coordinator(const std::vector<std::string>& extra = {});
  void start_worker(const std::string& name, const std::string& role = "");
  sys::Child& worker(const std::string& name) { return workers_.at(name); }
  sys::Child& coordinator() { return coordinator_; }
  void restart_coordinator();
  // `laof <args>` with the role's configuration (default: the pool's client).
  CliRun cli(const std::vector<std::string>& args, const std::string& role = "",
             std::chrono::seconds timeout = std::chrono::seconds(60));
  // laof_rogue MODE SECONDS JOB [extra] with the role's configuration; started in the
  // background.
  sys::Child rogue(const std::string& mode, double seconds, const std::string& job,
                   const std::string& role, const std::string& log_name,
                   const std::vector<std::string>& extra = {});
  // Submits tests/service/jobs/<file> with overrides as the pool's client; returns the job.
  std::string submit(const std::string& file, const std::vector<std::string>& overrides);
  service::JobStatusMsg wait_done(const std::string& job,
                                  std::chrono::seconds deadline = std::chrono::seconds(120));
  std::string result_sha(const std::string& job);
  // Waits until the pool's client sees `n` workers (false at the deadline).
  bool wait_workers(size_t n, std::chrono::seconds deadline);
  service::ClientSession& session();
  std::string log(const std::string& name) const;
  const std::string& dir() const { return dir_; }

 private:
  bool secure_;
  int domain_;
  std::string ns_, dir_;
  sys::Child coordinator_;
  std::vector<std::string> coordinator_extra_;  // restart_coordinator starts it with these
  std::map<std::string, sys::Child> workers_;
  std::unique_ptr<service::ClientSession> session_;
  int runs_ = 0;
};

using laof::testutil::json_field;  // tests/common/service_checks.h
using laof::testutil::reference_sha;
bool contains(const std::string& text, const std::string& what);

}  // namespace laof::security_testing
