#include "transport/client_session.h"

#include <stdexcept>
#include <thread>
#include <vector>

#include "transport/origin.h"

namespace laof::service {
namespace {

const std::string& checked(const std::string& client) {
  if (!partition_safe_id(client))
    throw std::invalid_argument("client id '" + client.substr(0, 64) +
                                "' must be 1-256 characters of [A-Za-z0-9_.:@-]");
  return client;
}

}  // namespace

ClientSession::ClientSession(const ServiceArgs& args, const std::string& client)
    : args_(args),
      participant_(args.dds),
      topics_(participant_),
      pub_(make_publisher(participant_,
                          client.empty() ? args.ns : from_partition(args.ns, checked(client)))),
      sub_(make_subscriber(participant_,
                           std::vector<std::string>{args.ns, from_partition(args.ns, "*")})),
      submit_writer_(make_writer(pub_.get(), topics_.submit, Profile::kCommand)),
      cancel_writer_(make_writer(pub_.get(), topics_.cancel, Profile::kCommand)),
      status_reader_(make_reader(sub_.get(), topics_.job_status, Profile::kState)),
      result_reader_(make_reader(sub_.get(), topics_.job_result, Profile::kState)),
      worker_reader_(make_reader(sub_.get(), topics_.worker_status, Profile::kState)),
      admission_reader_(make_reader(sub_.get(), topics_.admission, Profile::kState)),
      log_reader_(make_reader(sub_.get(), topics_.log, Profile::kLog)) {}

bool ClientSession::wait_coordinator(std::chrono::milliseconds deadline) {
  const auto end = std::chrono::steady_clock::now() + deadline;
  const int a = wait_matched(submit_writer_, 1, deadline);
  const auto left =
      std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
  const int b = wait_matched(cancel_writer_, 1, std::max(left, std::chrono::milliseconds(0)));
  return a > 0 && b > 0;
}

void ClientSession::settle(std::chrono::milliseconds deadline) {
  // Readers get the writers' history once matched: wait for the coordinator's writers to
  // match (status, results, logs), then for their history, each with the deadline.
  const auto end = std::chrono::steady_clock::now() + deadline;
  for (const Entity* r : {&status_reader_, &result_reader_, &log_reader_}) {
    for (;;) {
      dds_subscription_matched_status_t st{};
      check(dds_get_subscription_matched_status(r->get(), &st), "subscription_matched_status");
      if (st.current_count > 0 || std::chrono::steady_clock::now() >= end) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    const auto left = std::max<int64_t>(0, std::chrono::duration_cast<std::chrono::milliseconds>(
                                               end - std::chrono::steady_clock::now())
                                               .count());
    dds_reader_wait_for_historical_data(r->get(), DDS_MSECS(left));
  }
  poll();
}

void ClientSession::poll() {
  drain<laof_wire_JobStatus>(status_reader_.get(),
                             [&](const laof_wire_JobStatus& s, const dds_sample_info_t& i) {
                               if (!i.valid_data) return;
                               JobStatusMsg m = from_wire(s);
                               if (validate(m).empty()) jobs_[m.job_id] = m;
                             });
  drain<laof_wire_JobResult>(result_reader_.get(),
                             [&](const laof_wire_JobResult& s, const dds_sample_info_t& i) {
                               if (!i.valid_data) return;
                               JobResultMsg m = from_wire(s);
                               if (validate(m).empty()) results_[m.job_id] = m;
                             });
  drain<laof_wire_WorkerStatus>(worker_reader_.get(), [&](const laof_wire_WorkerStatus& s,
                                                          const dds_sample_info_t& i) {
    if (i.valid_data && i.instance_state == DDS_IST_ALIVE) {
      WorkerStatusMsg m = from_wire(s);
      if (!validate(m).empty()) return;
      if (m.state == WorkerState::kStopping) {
        workers_.erase(m.worker_id);
        return;
      }
      worker_instances_[i.instance_handle] = m.worker_id;
      workers_[m.worker_id] = m;
    } else if (auto it = worker_instances_.find(i.instance_handle); it != worker_instances_.end()) {
      workers_.erase(it->second);
      worker_instances_.erase(it);
    }
  });
  drain<laof_wire_WorkerAdmission>(
      admission_reader_.get(), [&](const laof_wire_WorkerAdmission& s, const dds_sample_info_t& i) {
        if (i.valid_data && i.instance_state == DDS_IST_ALIVE) {
          AdmissionMsg m = from_wire(s);
          if (!validate(m).empty()) return;
          admission_instances_[i.instance_handle] = m.worker_id;
          admissions_[m.worker_id] = m;
        } else if (auto it = admission_instances_.find(i.instance_handle);
                   it != admission_instances_.end()) {
          admissions_.erase(it->second);
          admission_instances_.erase(it);
        }
      });
  drain<laof_wire_LogLine>(log_reader_.get(),
                           [&](const laof_wire_LogLine& s, const dds_sample_info_t& i) {
                             if (i.valid_data) logs_.push_back(from_wire(s));
                           });
}

void ClientSession::submit(const SubmitMsg& m) {
  write_msg(submit_writer_, m);
}
JobStatusMsg ClientSession::submit_and_wait_ack(const SubmitMsg& m,
                                                std::chrono::milliseconds timeout) {
  submit(m);
  const auto end = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    poll();
    if (const JobStatusMsg* st = find_request(m.request_id)) return *st;
    if (std::chrono::steady_clock::now() > end)
      throw std::runtime_error("the coordinator did not acknowledge the job (request " +
                               m.request_id + ") within " + std::to_string(timeout.count()) +
                               " ms");
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}
void ClientSession::cancel(const CancelMsg& m) {
  write_msg(cancel_writer_, m);
}

const JobStatusMsg* ClientSession::find_request(const std::string& request_id) const {
  for (const auto& [id, st] : jobs_)
    if (st.request_id == request_id) return &st;
  return nullptr;
}

}  // namespace laof::service
