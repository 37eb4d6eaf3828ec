#include "coordinator/coordinator.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string_view>
#include <thread>

#include "coordinator/admission.h"
#include "coordinator/job_setup.h"
#include "coordinator/strings.h"
#include "io/atomic_file.h"
#include "io/files.h"
#include "jobs/job_spec.h"
#include "jobs/numerics_fingerprint.h"
#include "transport/job_details.h"

namespace laof::service {
namespace {

int64_t steady_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

Coordinator::Coordinator(const ServiceArgs& args, CoordinatorOptions opt)
    : args_(args),
      opt_(std::move(opt)),
      participant_(args.dds),
      topics_(participant_),
      pub_(make_status_publisher(participant_, args)),
      // "<ns>.from.*" and "<ns>.coord.*": the partitions each worker and client writes in
      // (transport/origin.h).
      sub_(make_subscriber(participant_,
                           std::vector<std::string>{args.ns, from_partition(args.ns, "*")})),
      coord_sub_(make_subscriber(
          participant_,
          std::vector<std::string>{coord_partition(args.ns), coord_partition(args.ns, "*")})),
      status_writer_(make_writer(pub_.get(), topics_.job_status, Profile::kState)),
      result_writer_(make_writer(pub_.get(), topics_.job_result, Profile::kState)),
      log_writer_(make_writer(pub_.get(), topics_.log, Profile::kLog)),
      submit_reader_(make_reader(sub_.get(), topics_.submit, Profile::kCommand)),
      cancel_reader_(make_reader(sub_.get(), topics_.cancel, Profile::kCommand)),
      worker_reader_(make_reader(sub_.get(), topics_.worker_status, Profile::kState)),
      result_reader_(make_reader(coord_sub_.get(), topics_.shard_result, Profile::kBulk)),
      ws_(participant_),
      origins_(args.ns, opt_.bind_ids) {
  if (opt_.state_dir.empty()) throw std::invalid_argument("--state DIR is required");
  for (auto& r : opt_.out_roots) {
    if (r.empty()) throw std::invalid_argument("--out-root: an empty directory name");
    r = std::filesystem::absolute(r).lexically_normal().string();
  }
  if (!opt_.out_roots.empty())
    spdlog::info("job outputs allowed only under: {}", join(opt_.out_roots, ", "));
  faults_ = coordinator_test_faults_from_env();
  if (faults_.any())
    spdlog::warn("coordinator: test fault injection {}='{}' is active", kCoordinatorFaultEnv,
                 std::getenv(kCoordinatorFaultEnv));
  admission_writer_ = make_writer(pub_.get(), topics_.admission, Profile::kState);
  if (opt_.numerics_fingerprint.empty()) {
    const auto t0 = Clock::now();
    expected_fingerprint_ = jobs::numerics_fingerprint();
    spdlog::info(
        "numerics fingerprint {} (this build on this CPU, {:.0f} ms): workers announcing "
        "another are refused (--numerics-fingerprint HEX|any to choose)",
        expected_fingerprint_,
        std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  } else {
    expected_fingerprint_ = parse_fingerprint_option(opt_.numerics_fingerprint);
    spdlog::info("numerics fingerprint required of workers: {} (--numerics-fingerprint)",
                 expected_fingerprint_);
  }
  opt_.state_dir = std::filesystem::absolute(opt_.state_dir).lexically_normal().string();
  io::make_dirs(opt_.state_dir + "/jobs");
  ws_.attach_reader(submit_reader_.get());
  ws_.attach_reader(cancel_reader_.get());
  ws_.attach_reader(worker_reader_.get());
  ws_.attach_reader(result_reader_.get());
  attempt_ = now_ms() * 1000;  // distinct from any attempt of an earlier incarnation
  recover();
}

Coordinator::~Coordinator() = default;

void Coordinator::run(const sys::StopSignals& stop) {
  spdlog::info("coordinator up: domain {}, partition '{}', state '{}'", participant_.domain(),
               args_.ns, opt_.state_dir);
  auto next_tick = Clock::now();
  while (!stop.stopping()) {
    ws_.wait(std::chrono::milliseconds(100));
    if (stop.stopping()) break;
    try {
      // Each sample is handled on its own (guarded): whatever one throws is logged and, when
      // it concerns a running job, fails that job; the loop and the other samples go on.
      drain<laof_wire_Submit>(submit_reader_.get(),
                              [&](const laof_wire_Submit& s, const dds_sample_info_t& i) {
                                if (!i.valid_data) return;
                                const SubmitMsg m = from_wire(s);
                                if (!from_owner(submit_reader_, i, false, m.client, "submission"))
                                  return;
                                guarded("a submission", "", [&] { on_submit(m); });
                              });
      drain<laof_wire_Cancel>(cancel_reader_.get(),
                              [&](const laof_wire_Cancel& s, const dds_sample_info_t& i) {
                                if (!i.valid_data) return;
                                const CancelMsg m = from_wire(s);
                                if (!from_owner(cancel_reader_, i, false, m.client, "cancel"))
                                  return;
                                guarded("a cancel", m.job_id, [&] { on_cancel(m); });
                              });
      const auto drain_status = [&] {
        drain<laof_wire_WorkerStatus>(
            worker_reader_.get(), [&](const laof_wire_WorkerStatus& s, const dds_sample_info_t& i) {
              guarded("a worker status", "", [&] { on_worker_sample(s, i); });
            });
      };
      drain_status();
      drain<laof_wire_TensorChunk>(
          result_reader_.get(), [&](const laof_wire_TensorChunk& s, const dds_sample_info_t& i) {
            if (!i.valid_data) return;
            const ChunkView c = from_wire(s);
            if (!from_owner(result_reader_, i, true, c.worker_id, "result chunk")) return;
            guarded("a result chunk", c.job_id, [&] { on_chunk(c); });
          });
      if (Clock::now() >= next_tick) {
        // The heartbeats that came in while the chunks above were handled (with a large model
        // a step's last result, its reduction, optimizer step and the next step's parameter
        // sends take seconds) are read before tick() judges who is silent: else a busy
        // coordinator loses live workers and sends their tasks again.
        drain_status();
        tick();
        next_tick = Clock::now() + std::chrono::milliseconds(50);
      }
    } catch (const std::exception& e) {
      spdlog::error("error in the coordinator loop: {}", e.what());
    }
  }
  spdlog::info("coordinator stopping (signal {})", stop.signal());
}

bool Coordinator::from_owner(const Entity& reader, const dds_sample_info_t& i, bool coord,
                             const std::string& id, const char* what) {
  const std::string why = origins_.refusal(reader.get(), i, coord, id);
  if (why.empty()) return true;
  if (refused_writers_.size() > 4096) refused_writers_.clear();  // log them again, rarely
  if (refused_writers_.insert(i.publication_handle).second)
    spdlog::warn("ignoring a {} (and whatever else its writer sends that way): {}", what,
                 why.substr(0, 300));
  return false;
}

void Coordinator::guarded(const char* what, const std::string& job_id,
                          const std::function<void()>& f) {
  std::string error;
  try {
    f();
    return;
  } catch (const std::exception& e) {
    error = e.what();
  } catch (...) {
    error = "unknown exception";
  }
  spdlog::error("error handling {}: {}", what, error);
  try {
    if (Job* job = active_job(job_id))
      end_job(*job, JobState::kFailed,
              std::string("coordinator error handling ") + what + ": " + error);
  } catch (const std::exception& e) {
    spdlog::error("failing job {} after that error: {}", job_id, e.what());
  }
}

void Coordinator::on_submit(const SubmitMsg& m) {
  if (auto e = validate(m); !e.empty()) {
    spdlog::warn("ignoring submission: {}", e);
    return;
  }
  if (auto it = requests_.find(m.request_id); it != requests_.end()) {
    if (auto j = jobs_.find(it->second); j != jobs_.end()) publish(*j->second);
    return;  // a retry of a submission already handled
  }
  proto::JobSpec spec;
  std::string reason;
  try {
    spec = jobs::parse_spec(m.spec_text);
    check_spec(spec);
    check_out_roots(spec, opt_.out_roots);
  } catch (const std::exception& e) {
    reason = e.what();
  }
  if (!reason.empty()) {
    reject(m, spec, reason);
    return;
  }
  const int64_t seq = next_seq_++;
  const std::string id = sanitize_name(spec.name()) + "-" + std::to_string(seq);
  const std::string dir = opt_.state_dir + "/jobs/" + id;
  std::unique_ptr<Job> job;
  try {
    const std::string text = jobs::spec_text(spec);
    io::make_dirs(dir);
    io::write_file_atomic(dir + "/spec.textproto", text);
    job = new_job(id, dir, spec, text, m.request_id, JobState::kQueued);
    job->status.owner = m.client;
    job->journal.append("submitted " + std::to_string(seq) + " " + std::to_string(now_ms()) + " " +
                        m.request_id);
    if (!m.client.empty()) job->journal.append("owner " + m.client);
    job->journal.append("state queued");
  } catch (const std::exception& e) {
    std::error_code ec;  // nothing half-written is left for the next start to recover
    std::filesystem::remove_all(dir, ec);
    reject(m, spec, std::string("cannot record the job in the state directory: ") + e.what());
    return;
  }
  requests_[m.request_id] = job->id;
  queue_.push_back(id);
  jobs_[id] = std::move(job);
  publish(*jobs_[id]);
  job_log(id, SPDLOG_LEVEL_INFO, "accepted from '" + m.client + "', queued");
}

std::unique_ptr<Coordinator::Job> Coordinator::new_job(const std::string& id,
                                                       const std::string& dir, proto::JobSpec spec,
                                                       std::string spec_text,
                                                       const std::string& request_id,
                                                       JobState state) {
  auto job = std::make_unique<Job>();
  job->id = id;
  job->dir = dir;
  job->spec = std::move(spec);
  job->spec_text = std::move(spec_text);
  job->journal = Journal(dir + "/journal.log");
  job->status.job_id = id;
  job->status.request_id = request_id;
  job->status.name = job->spec.name();
  job->status.kind = job_kind(job->spec);
  job->status.state = state;
  job->status.total = job->spec.training().steps();  // 0 but for training jobs
  return job;
}

void Coordinator::reject(const SubmitMsg& m, const proto::JobSpec& spec,
                         const std::string& reason) {
  JobStatusMsg st;
  st.job_id = "rejected." + m.request_id;
  st.request_id = m.request_id;
  st.name = spec.name();
  st.kind = job_kind(spec);
  st.state = JobState::kRejected;
  st.message = reason;
  st.updated_ms = now_ms();
  requests_[m.request_id] = st.job_id;
  spdlog::warn("rejected submission {} from '{}': {}", m.request_id, m.client, reason);
  write_msg(status_writer_, st);
}

void Coordinator::on_cancel(const CancelMsg& m) {
  if (auto e = validate(m); !e.empty()) {
    spdlog::warn("ignoring cancel: {}", e);
    return;
  }
  auto it = jobs_.find(m.job_id);
  if (it == jobs_.end()) {
    spdlog::warn("cancel for unknown job '{}'", m.job_id);
    return;
  }
  Job& job = *it->second;
  if (terminal(job.status.state)) return;
  // The owner (or an admin) cancels; a job whose owner is unknown (journalled before owners
  // were recorded, or submitted without a client id) may be cancelled by anyone, as before.
  const std::string& owner = job.status.owner;
  const bool admin =
      std::find(opt_.admins.begin(), opt_.admins.end(), m.client) != opt_.admins.end();
  if (!owner.empty() && m.client != owner && !admin) {
    // The job's log carries the refusal, so the canceller (laof cancel) sees it.
    job_log(job.id, SPDLOG_LEVEL_WARN,
            "cancel from '" + m.client + "' refused: the job belongs to '" + owner +
                "' (only its owner or an --admin id may cancel it)");
    return;
  }
  end_job(job, JobState::kCancelled,
          "cancelled by '" + m.client + "'" + (admin && m.client != owner ? " (admin)" : ""));
}

Coordinator::Job* Coordinator::active_job(const std::string& id) {
  if (std::find(active_.begin(), active_.end(), id) == active_.end()) return nullptr;
  return jobs_.at(id).get();
}

void Coordinator::on_chunk(const ChunkView& c) {
  // Results (and task failures) count only from workers of the pool (issue 8: anyone on an
  // unsecured domain can write this topic; a forged failure would count against the job).
  if (workers_.find(c.worker_id) == workers_.end()) {
    spdlog::debug("result chunk from unknown worker '{}': dropped", c.worker_id.substr(0, 64));
    return;
  }
  Job* running = active_job(c.job_id);
  if (!running) {
    spdlog::debug("result chunk for job '{}' that is not running: dropped", c.job_id);
    return;
  }
  Job& job = *running;
  int64_t task = -1;
  try {
    task = job.driver->on_chunk(c);
  } catch (const TaskFailed& e) {
    if (std::string_view(e.what()).starts_with(kAssignmentDropped)) {
      job.late.insert(c.worker_id);  // not an error of its compute: send the tasks elsewhere
      const auto back = job.sched.lost(c.worker_id);
      if (!back.empty())
        job_log(job.id, SPDLOG_LEVEL_WARN,
                "worker " + c.worker_id + " " + e.what() + "; reassigning tasks " +
                    join_tasks(back) + " (it gets no more tasks of this job until it answers)");
      return;
    }
    task_error(job, c.worker_id, e.task, e.what());
    return;
  } catch (const std::exception& e) {
    spdlog::warn("result chunk from '{}' dropped: {}", c.worker_id, e.what());
    return;
  }
  job.late.erase(c.worker_id);  // it answers again
  // kBatchPart (a range owner's sum) goes on to the batch checks below, like a task.
  if (task != JobDriver::kBatchPart && (task < 0 || !job.sched.complete(task))) return;
  // A task record is one fdatasync; only task-by-task jobs (evaluation, flow, datasets) read
  // them back. A stepwise job (training, distillation) resumes from its last checkpoint and
  // redoes the step in flight, so its durable point is the step record below (issue 14: no
  // per-shard fdatasync for training tasks).
  if (task >= 0 && !job.driver->stepwise())
    job.journal.append("task " + to_string(job.driver->task_kind()) + " " + std::to_string(task) +
                       " " + c.worker_id);
  if (!job.sched.idle()) {
    if (!job.driver->stepwise() &&
        Clock::now() - job.last_publish > std::chrono::milliseconds(250)) {
      job.status.step = job.driver->progress();  // long batches: progress per task
      update_rate(job);
      publish(job);
    }
    return;
  }
  // A sharded reduction's step also waits for every range owner's sum (kBatchPart above).
  if (!job.driver->batch_ready()) return;
  // Test-only (test_faults.h): a coordinator kept busy by a batch's last result.
  if (faults_.slow_last_result.count() > 0) std::this_thread::sleep_for(faults_.slow_last_result);
  job.driver->batch_done(*this);
  if (auto r = job.driver->batch_record(); !r.empty()) job.journal.append(r);
  job.status.step = job.driver->progress();
  job.status.stage = job.driver->stage();
  job.status.loss = job.driver->loss();
  update_rate(job);
  job.status.message =
      job.drained.empty() ? "" : "drained " + join(job.drained, ", ") + " (task errors)";
  job.status.waiting_for.clear();
  publish(job);
  job.sched.clear();
  advance(job);  // the next step goes out now, not at the next tick
}

void Coordinator::tick() {
  const auto now = Clock::now();
  std::vector<std::string> stale;
  for (auto& [id, w] : workers_) {
    if (now - w.last_seen > opt_.worker_timeout) stale.push_back(id);
    if (!w.ready) {
      dds_publication_matched_status_t a{}, p{};
      dds_get_publication_matched_status(w.assign_writer.get(), &a);
      dds_get_publication_matched_status(w.params_writer.get(), &p);
      w.ready = a.current_count > 0 && p.current_count > 0;
    }
  }
  for (const auto& [id, r] : refused_)
    if (now - r.last_seen > opt_.worker_timeout) stale.push_back(id);
  for (const auto& id : stale) lose_worker(id, "sent no heartbeat within the worker timeout");
  for (size_t i = 0; i < queue_.size() && static_cast<int>(active_.size()) < opt_.max_jobs;) {
    Job& job = *jobs_[queue_[i]];
    if (!may_start(job)) {
      ++i;
      continue;
    }
    queue_.erase(queue_.begin() + static_cast<std::ptrdiff_t>(i));
    const std::string id = job.id;
    guarded("the start of a job", id, [&] { start(job); });
  }
  const std::vector<std::string> running = active_;  // advance() may end a job
  for (const std::string& id : running)
    if (Job* job = active_job(id)) guarded("a job's next tasks", id, [&] { advance(*job); });
}

// A queued job may start unless an unfinished job submitted before it (running, or queued
// ahead of it) conflicts with it (writes a directory it uses, or uses one it writes).
bool Coordinator::may_start(const Job& job) const {
  for (const std::string& id : active_)
    if (conflict(jobs_.at(id)->spec, job.spec)) return false;
  for (const std::string& id : queue_) {
    if (id == job.id) break;
    if (conflict(jobs_.at(id)->spec, job.spec)) return false;
  }
  return true;
}

void Coordinator::start(Job& job) {
  try {
    job.driver =
        make_driver(job.spec, job.spec_text, job.id, job.dir, job.journal_state, job.journal);
  } catch (const std::exception& e) {
    end_job(job, JobState::kFailed, std::string("cannot start: ") + e.what());
    return;
  }
  active_.push_back(job.id);
  job.journal.append("state running");
  job.status.state = JobState::kRunning;
  job.status.stage = job.driver->stage();
  job.status.total = job.driver->total();
  job.status.step = job.driver->progress();
  job.rate = io::RateWindow(steady_ms());
  job.rate_progress = job.status.step;
  job.sched.clear();
  publish(job);
  const int64_t from = job.status.step;
  job_log(job.id, SPDLOG_LEVEL_INFO,
          from > 0 ? "running, resumed from the checkpoint at step " + std::to_string(from)
                   : std::string("running"));
}

void Coordinator::advance(Job& job) {
  // Every task of the batch is in but the batch is not complete: a sharded reduction's step
  // waits for its range owners' sums. Nothing to send; the step timeout below still applies.
  const bool awaiting = job.sched.idle() && job.sched.done() > 0;
  if (job.sched.idle() && !awaiting) {
    if (job.driver->finished()) {
      try {
        job.result = job.driver->finish();
        proto::JobDetails details = job.driver->details();
        add_ids(details.mutable_drained(), job.drained);  // the workers the job gave up on
        job.result.details_json = details_json(details);
      } catch (const std::exception& e) {
        end_job(job, JobState::kFailed, std::string("cannot write the result: ") + e.what());
        return;
      }
      job.has_result = true;
      io::write_file_atomic(job.dir + "/result.json", job.result.details_json);
      char loss[32];
      std::snprintf(loss, sizeof loss, "%.9g", static_cast<double>(job.result.final_loss));
      job.journal.append("result " + std::to_string(job.result.steps) + " " + loss + " " +
                         (job.result.params_sha256.empty() ? "-" : job.result.params_sha256) +
                         (job.spec.has_training() ? " final.safetensors" : " -"));
      write_msg(result_writer_, job.result);
      job_log(job.id, SPDLOG_LEVEL_INFO,
              job.spec.has_training() ? "done: " + std::to_string(job.result.steps) +
                                            " steps, params sha256 " + job.result.params_sha256
                                      : "done: " + std::to_string(job.result.steps) + " tasks, " +
                                            job.result.details_json);
      end_job(job, JobState::kDone, "");
      return;
    }
    job.sched.add(job.driver->next_batch());
    job.batch_started = job.last_late_report = Clock::now();
  }
  if (!awaiting) send_tasks(job);
  if (!active_job(job.id)) return;
  // With no admitted worker the job waits like any job without workers (the step timeout's
  // reports go on); its status says why nothing runs, until a worker is admitted.
  const bool no_workers = live_workers().empty();
  const bool says_why = job.status.message.find("waiting for workers: ") != std::string::npos;
  if (no_workers) {
    const std::string why = no_workers_reason();
    if (job.status.message.find(why) == std::string::npos) {
      job.status.message = why;
      publish(job);
      job_log(job.id, refused_.empty() ? SPDLOG_LEVEL_INFO : SPDLOG_LEVEL_WARN, why);
    }
  } else if (says_why) {
    job.status.message.clear();
    publish(job);
  }
  const auto now = Clock::now();
  if (now - job.batch_started > opt_.step_timeout &&
      now - job.last_late_report > opt_.step_timeout) {
    job.last_late_report = now;
    // Shard tasks write nothing, so a second copy of one is harmless (the first result counts,
    // the bits are the same). Flow, dataset and evaluation tasks write shared files and may
    // legitimately run long: those are only reported.
    const double late = std::chrono::duration<double>(now - job.batch_started).count();
    if (job.driver->stepwise()) reassign_late(job);
    auto waiting = job.sched.waiting_for();
    if (awaiting) waiting = job.driver->awaiting_from();
    job.status.waiting_for = join(waiting, ",");
    const std::string what = job.driver->stepwise()
                                 ? "step " + std::to_string(job.driver->progress())
                                 : job.driver->stage() + " tasks";
    update_rate(job);  // a stalled job's current rate decays
    job.status.message =
        what + " late (" + std::to_string(int(late)) +
        " s): " + (waiting.empty() ? no_workers_reason() : "waiting for " + join(waiting, ", "));
    publish(job);
    job_log(job.id, SPDLOG_LEVEL_WARN, job.status.message);
    // Range owners silent for two step timeouts: the step is given up and the job rolls back
    // to its last checkpoint with the ranges given out again (the bits stay the same).
    const double timeout_s = std::chrono::duration<double>(opt_.step_timeout).count();
    if (awaiting && late > 2 * timeout_s && !waiting.empty() &&
        job.driver->worker_lost(waiting.front())) {
      job.sched.clear();
      job_log(job.id, SPDLOG_LEVEL_WARN,
              "range owner " + waiting.front() +
                  " did not report its sums: rolling back to the last checkpoint");
    }
  }
}

void Coordinator::end_job(Job& job, JobState state, const std::string& message) {
  try {
    job.journal.append("state " + to_string(state) + (message.empty() ? "" : " " + message));
  } catch (const std::exception& e) {  // the job still ends here; a restart would rerun it
    spdlog::error("job {}: cannot journal its end ({}): {}", job.id, to_string(state), e.what());
  }
  job.status.state = state;
  job.status.message = message;
  job.status.waiting_for.clear();
  if (job.driver) {
    job.status.step = job.driver->progress();
    try {
      job.driver->end(*this);  // range owners forget the job
    } catch (const std::exception& e) {
      spdlog::warn("job {}: telling its workers it ended: {}", job.id, e.what());
    }
  }
  job.driver.reset();
  job.sched.clear();
  active_.erase(std::remove(active_.begin(), active_.end(), job.id), active_.end());
  queue_.erase(std::remove(queue_.begin(), queue_.end(), job.id), queue_.end());
  publish(job);
  if (state != JobState::kDone)
    job_log(job.id, state == JobState::kFailed ? SPDLOG_LEVEL_ERROR : SPDLOG_LEVEL_INFO,
            to_string(state) + (message.empty() ? "" : ": " + message));
}

void Coordinator::update_rate(Job& job) {
  const int64_t now = steady_ms();
  if (const int64_t done = job.status.step - job.rate_progress; done > 0) {
    job.rate.add(now, static_cast<double>(done));
    job.rate_progress = job.status.step;
  }
  const double per_s = job.rate.per_second(now);
  job.status.samples_per_s = per_s * job.driver->samples_per_unit();
  job.status.eta_s =  // -1: unknown, nothing finished within the window
      per_s > 0 ? static_cast<double>(job.status.total - job.status.step) / per_s : -1.0;
}

void Coordinator::publish(Job& job) {
  job.status.updated_ms = now_ms();
  job.last_publish = Clock::now();
  try {
    write_msg(status_writer_, job.status);
  } catch (const DdsError& e) {
    spdlog::error("publishing the status of {}: {}", job.id, e.what());
  }
}

void Coordinator::job_log(const std::string& job, int level, const std::string& text) {
  spdlog::log(static_cast<spdlog::level::level_enum>(level), "job {}: {}", job, text);
  LogMsg m{job, "coordinator", now_ms(), level, text};
  try {
    write_msg(log_writer_, m);
  } catch (const DdsError& e) {
    spdlog::error("publishing a log line: {}", e.what());
  }
}

}  // namespace laof::service
