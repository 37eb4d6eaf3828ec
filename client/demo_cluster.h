#pragma once
// What `laof demo` needs of the service: a coordinator and N workers started as child
// processes on loopback (deploy/dds/loopback.xml), and jobs submitted and watched through a
// ClientSession. Every process started here is stopped when the LocalCluster is destroyed
// (SIGTERM, so each deletes its DDS participant; SIGKILL after 10 s), on errors and on Ctrl-C
// too. Every wait has a deadline.
#include <sys/types.h>

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "laof/job.pb.h"
#include "transport/client_session.h"

namespace laof::cli {

// Set by SIGINT / SIGTERM while a demo runs; long waits check it and throw.
bool interrupted();
void install_interrupt_handler();

class LocalCluster {
 public:
  // Starts the coordinator (state in log_dir/state) and `workers` workers with `threads`
  // threads each; logs in log_dir. Binaries are found next to this executable's build
  // directory (../server, ../workers) or in $LAOF_BIN_DIR.
  LocalCluster(const std::string& log_dir, int workers, int threads, const std::string& dds_config);
  ~LocalCluster();
  LocalCluster(const LocalCluster&) = delete;
  LocalCluster& operator=(const LocalCluster&) = delete;

  service::ClientSession& session() { return *session_; }
  const service::ServiceArgs& args() const { return args_; }
  void stop();  // idempotent

 private:
  pid_t spawn(const std::vector<std::string>& argv, const std::string& log);
  std::vector<pid_t> pids_;
  service::ServiceArgs args_;
  std::unique_ptr<service::ClientSession> session_;
};

struct JobOutcome {
  std::string job_id, name;
  std::string state;  // service::to_string of the job's last JobState
  std::string message;
  service::JobResultMsg result;
};

// Submits the jobs (directories made absolute), then polls until every one is done, failed,
// rejected or cancelled, or `deadline` passes (throws). `progress` gets one line per job
// whenever its status changes.
std::vector<JobOutcome> run_jobs(LocalCluster& c, const std::vector<proto::JobSpec>& specs,
                                 std::chrono::seconds deadline,
                                 const std::function<void(const std::string&)>& progress);

}  // namespace laof::cli
