// The coordinator's worker pool: workers joining and leaving, which workers get a job's tasks,
// and what happens when one fails them (lost, late, dropped an assignment, task errors).
#include <spdlog/spdlog.h>

#include "coordinator/admission.h"
#include "coordinator/coordinator.h"
#include "coordinator/strings.h"

namespace laof::service {

void Coordinator::on_worker_sample(const laof_wire_WorkerStatus& s, const dds_sample_info_t& i) {
  if (i.valid_data && i.instance_state == DDS_IST_ALIVE) {
    WorkerStatusMsg m = from_wire(s);
    if (auto e = validate(m); !e.empty()) {
      spdlog::warn("ignoring worker status: {}", e);
      return;
    }
    if (!from_owner(worker_reader_, i, false, m.worker_id, "worker status")) return;
    worker_instances_[i.instance_handle] = m.worker_id;
    on_worker(m);
  } else {
    auto it = worker_instances_.find(i.instance_handle);
    if (it == worker_instances_.end()) return;
    const std::string id = it->second;
    // Only the worker's own writer may end its instance (a dispose by another writer is not
    // the worker leaving).
    if (!from_owner(worker_reader_, i, false, id, "worker status change")) return;
    worker_instances_.erase(it);
    lose_worker(id,
                "lost (its status instance is no longer alive: the process "
                "ended or its lease expired)");
  }
}

void Coordinator::on_worker(const WorkerStatusMsg& m) {
  auto it = workers_.find(m.worker_id);
  if (m.state == WorkerState::kStopping) {
    lose_worker(m.worker_id, "stopping");
    return;
  }
  if (auto why = admission_refusal(expected_fingerprint_, m.numerics_fingerprint); !why.empty()) {
    // (A worker that was admitted cannot change its fingerprint, but one restarted under the
    // same name on another host can.)
    if (it != workers_.end()) lose_worker(m.worker_id, "restarted with another fingerprint");
    refuse(m, why);
    return;
  }
  if (refused_.erase(m.worker_id) > 0)
    spdlog::info("worker {} now announces the pool's numerics fingerprint", m.worker_id);
  if (it != workers_.end() &&
      (it->second.status.pid != m.pid || it->second.status.host != m.host)) {
    // A new process under the name (killed and restarted at once): its status took over the
    // instance before the old process's lease ended, so the instance never stopped being
    // alive. The old process's tasks are lost with it; the new one joins afresh.
    lose_worker(m.worker_id, "restarted (pid " + std::to_string(m.pid) + " on " + m.host +
                                 ", was pid " + std::to_string(it->second.status.pid) + " on " +
                                 it->second.status.host + ")");
    it = workers_.end();
  }
  if (it == workers_.end()) {
    Worker w;
    w.publisher = make_publisher(participant_, worker_partition(args_.ns, m.worker_id));
    w.assign_writer = make_writer(w.publisher.get(), topics_.assign, Profile::kCommand);
    w.params_writer = make_writer(w.publisher.get(), topics_.params, Profile::kBulk);
    it = workers_.emplace(m.worker_id, std::move(w)).first;
    spdlog::info("worker {} joined ({} threads, host {}, pid {}, numerics fingerprint {})",
                 m.worker_id, m.threads, m.host, m.pid, m.numerics_fingerprint);
    publish_admission(m, "");
  }
  it->second.status = m;
  it->second.last_seen = Clock::now();
}

void Coordinator::refuse(const WorkerStatusMsg& m, const std::string& reason) {
  auto [it, fresh] = refused_.try_emplace(m.worker_id);
  it->second.last_seen = Clock::now();
  if (!fresh && it->second.reason == reason) return;  // logged once
  it->second.reason = reason;
  spdlog::warn("worker {} refused (host {}, pid {}): {}; it gets no tasks", m.worker_id, m.host,
               m.pid, reason);
  publish_admission(m, reason);
}

void Coordinator::publish_admission(const WorkerStatusMsg& m, const std::string& reason) {
  try {
    write_msg(admission_writer_, AdmissionMsg{m.worker_id, reason.empty(), m.numerics_fingerprint,
                                              expected_fingerprint_, reason, now_ms()});
  } catch (const DdsError& e) {
    spdlog::error("publishing the admission of {}: {}", m.worker_id, e.what());
  }
}

std::string Coordinator::no_workers_reason() const {
  std::string s = "waiting for workers: ";
  if (!workers_.empty())  // joined, their partitions not matched yet
    s += std::to_string(workers_.size()) + " joining";
  else if (refused_.empty())
    s += "none has joined the pool";
  else
    s += "none admitted";
  if (refused_.empty()) return s;
  s += "; refused: ";
  bool first = true;
  for (const auto& [id, r] : refused_) {
    s += (first ? "" : "; ") + id + " (" + r.reason + ")";
    first = false;
  }
  return s;
}

void Coordinator::lose_worker(const std::string& id, const std::string& why) {
  const bool was_refused = refused_.erase(id) > 0;
  auto it = workers_.find(id);
  if (was_refused || it != workers_.end()) {
    try {
      dispose_admission(admission_writer_, id);
    } catch (const DdsError& e) {
      spdlog::error("disposing the admission of {}: {}", id, e.what());
    }
  }
  if (was_refused) spdlog::info("refused worker {} {}", id, why);
  if (it == workers_.end()) return;
  workers_.erase(it);
  spdlog::warn("worker {} {}", id, why);
  for (const std::string& active : active_) {
    Job& job = *jobs_[active];
    job.late.erase(id);                               // if it comes back, it starts afresh
    if (job.driver && job.driver->worker_lost(id)) {  // a range owner: the step starts again
      job.sched.clear();
      job_log(job.id, SPDLOG_LEVEL_WARN,
              "worker " + id + " " + why +
                  "; it owned ranges of the parameters: rolling back to the last checkpoint "
                  "and giving the ranges to the job's other workers (the bits are the same)");
      continue;
    }
    const auto back = job.sched.lost(id);
    if (!back.empty())
      job_log(job.id, SPDLOG_LEVEL_WARN,
              "worker " + id + " " + why + "; reassigning tasks " + join_tasks(back));
  }
}

void Coordinator::task_error(Job& job, const std::string& worker, int64_t task,
                             const std::string& error) {
  ++job.errors;
  auto& [count, last] = job.worker_errors[worker];
  ++count;
  last = error;
  job_log(job.id, SPDLOG_LEVEL_ERROR,
          "task " + std::to_string(task) + " failed on " + worker + ": " + error);
  if (count >= opt_.max_task_errors && job.drained.insert(worker).second) {
    job_log(job.id, SPDLOG_LEVEL_WARN,
            "worker " + worker + " drained: " + std::to_string(count) +
                " task errors in this job (it gets no more of its tasks; the job goes on "
                "elsewhere)");
    job.status.message = "drained " + join(job.drained, ", ") + " (task errors)";
    publish(job);
  }
  bool undrained = false;
  for (const WorkerSlot& w : live_workers())
    if (!job.drained.count(w.id)) undrained = true;
  if (!undrained || job.errors >= opt_.max_job_errors) {
    std::string who;
    for (const auto& [w, e] : job.worker_errors)
      who += (who.empty() ? "" : "; ") + w + " (" + std::to_string(e.first) +
             " errors, last: " + e.second + ")";
    end_job(job, JobState::kFailed,
            (undrained ? std::to_string(job.errors) + " task errors, the job's budget: "
                       : std::string("tasks failed on every worker: ")) +
                who);
    return;
  }
  job.sched.lost(worker);  // retry (its other tasks too) wherever there is room
}

std::vector<WorkerSlot> Coordinator::job_workers(const Job& job) const {
  std::vector<WorkerSlot> all, v;
  for (const WorkerSlot& w : live_workers())
    if (!job.drained.count(w.id)) all.push_back(w);
  for (const WorkerSlot& w : all)
    if (!job.late.count(w.id)) v.push_back(w);
  return v.empty() ? all : v;
}

void Coordinator::send_tasks(Job& job) {
  if (job.sched.pending() > 0) {
    std::vector<std::string> ids;
    for (const WorkerSlot& w : job_workers(job)) ids.push_back(w.id);
    for (const std::string& w : job.driver->prepare(ids, *this)) {
      spdlog::warn("handing the ranges of {} to {} failed", job.id, w);
      lose_worker(w, "could not be sent its ranges");
    }
    if (!active_job(job.id)) return;
  }
  const auto failed = assign_and_send(job.sched, job_workers(job),
                                      [&](const std::string& w, const std::vector<int64_t>& t) {
                                        job.driver->dispatch(w, t, *this);
                                      });
  for (const SendFailure& f : failed) {
    spdlog::warn("sending tasks of {} to {} failed: {}", job.id, f.worker, f.error);
    lose_worker(f.worker, "could not be sent its tasks");
  }
}

void Coordinator::reassign_late(Job& job) {
  bool moved = false;
  for (const std::string& w : job.sched.waiting_for()) {
    bool other = false;
    for (const WorkerSlot& s : live_workers())
      if (s.id != w && !job.late.count(s.id) && !job.drained.count(s.id)) other = true;
    if (!other) continue;  // nobody to give them to: keep waiting for it
    job.late.insert(w);
    const auto back = job.sched.lost(w);
    job_log(job.id, SPDLOG_LEVEL_WARN,
            "worker " + w + " is late: it holds tasks " + join_tasks(back) +
                " past the step timeout; reassigning them (it gets no more tasks of this job "
                "until it answers)");
    moved = true;
  }
  if (!moved) return;
  send_tasks(job);
  job.batch_started = Clock::now();  // the new holders get a whole step timeout
}

std::vector<WorkerSlot> Coordinator::live_workers() const {
  std::vector<WorkerSlot> v;
  for (const auto& [id, w] : workers_)
    if (w.ready) v.push_back({id, std::max(1, w.status.threads)});
  return v;
}

void Coordinator::send_assign(const std::string& worker, const AssignMsg& a) {
  auto it = workers_.find(worker);
  if (it == workers_.end()) throw std::runtime_error("unknown worker " + worker);
  if (faults_.fail_send_every > 0 && ++assigns_sent_ % faults_.fail_send_every == 0)
    throw std::runtime_error("injected dispatch failure (" + std::string(kCoordinatorFaultEnv) +
                             "=fail_send:" + std::to_string(faults_.fail_send_every) +
                             "): assignment " + std::to_string(assigns_sent_) + " of job " +
                             a.job_id + " to worker " + worker + " not sent");
  write_msg(it->second.assign_writer, a);
}

void Coordinator::send_tensor(const std::string& worker, const TensorHeader& h,
                              const std::vector<std::pair<const float*, uint64_t>>& parts) {
  auto it = workers_.find(worker);
  if (it == workers_.end()) throw std::runtime_error("unknown worker " + worker);
  write_tensor(it->second.params_writer, h, parts);
}

}  // namespace laof::service
