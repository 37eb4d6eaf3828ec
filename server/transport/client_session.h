#pragma once
// The client's view of a service: a participant that writes submissions and cancels and keeps
// the latest job status, job results, worker status, the coordinator's admission of each
// worker and the log lines it has received.
#include <chrono>
#include <map>
#include <string>
#include <vector>

#include "transport/topics.h"
#include "transport/wire.h"

namespace laof::service {

class ClientSession {
 public:
  // `client`: the id its submissions and cancels carry; non-empty, they are written in the
  // partition "<ns>.from.<client>" (transport/origin.h; a per-client DDS Security identity may
  // write nowhere else), else in "<ns>". Throws std::invalid_argument for an id that cannot
  // name a partition.
  explicit ClientSession(const ServiceArgs& args, const std::string& client = "");
  // Waits until the coordinator's readers matched (false after the deadline).
  bool wait_coordinator(std::chrono::milliseconds deadline);
  // Lets transient-local history arrive (status, results, workers, logs).
  void settle(std::chrono::milliseconds deadline);
  void poll();  // takes whatever arrived since the last call
  void submit(const SubmitMsg& m);
  // Submits `m` and polls until the coordinator acknowledges it: the first status of the job
  // of m.request_id (queued, or rejected with the reason). Throws std::runtime_error when
  // none arrives within `timeout`.
  JobStatusMsg submit_and_wait_ack(const SubmitMsg& m, std::chrono::milliseconds timeout);
  void cancel(const CancelMsg& m);
  const std::map<std::string, JobStatusMsg>& jobs() const { return jobs_; }
  const std::map<std::string, JobResultMsg>& results() const { return results_; }
  const std::map<std::string, WorkerStatusMsg>& workers() const { return workers_; }
  // By worker id; a worker without one has not been seen by a coordinator (yet).
  const std::map<std::string, AdmissionMsg>& admissions() const { return admissions_; }
  const std::vector<LogMsg>& logs() const { return logs_; }
  const JobStatusMsg* find_request(const std::string& request_id) const;

 private:
  ServiceArgs args_;
  Participant participant_;
  Topics topics_;
  Entity pub_, sub_;
  Entity submit_writer_, cancel_writer_;
  Entity status_reader_, result_reader_, worker_reader_, admission_reader_, log_reader_;
  std::map<std::string, JobStatusMsg> jobs_;
  std::map<std::string, JobResultMsg> results_;
  std::map<std::string, WorkerStatusMsg> workers_;
  std::map<dds_instance_handle_t, std::string> worker_instances_;
  std::map<std::string, AdmissionMsg> admissions_;
  std::map<dds_instance_handle_t, std::string> admission_instances_;
  std::vector<LogMsg> logs_;
};

}  // namespace laof::service
