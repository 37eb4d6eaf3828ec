#pragma once
// The coordinator: accepts jobs (laof_submit), keeps the worker pool (laof_worker_status,
// liveliness through the participant lease), runs jobs through their JobDrivers, journals
// everything in the state directory and publishes job status, results and log lines.
// Single-threaded: one loop over a waitset, no listeners.
//
// Several jobs at once: up to max_jobs jobs run interleaved (each has its own scheduler; a
// worker runs the assignments it gets in the order they arrive). Queued jobs start in
// submission order, except that a job waits while an earlier unfinished job writes a directory
// it reads or writes (dataset out_dir, flow dataset_dir; training reads data.dataset_dir), so
// `dataset -> flow -> train` submitted in that order runs in that order, while independent
// jobs share the pool. max_jobs 1 runs one job at a time in submission order.
//
// Faults (pool.cpp): no sample stops the loop (each is handled under guarded(): an exception
// fails the job it concerns, with the reason). A lost worker's tasks go elsewhere (a worker
// whose status comes from a new process -- another pid or host under its name -- is lost and
// joins afresh: its old process's tasks died with it); so do the shard tasks a worker holds
// past the step timeout, and those of an assignment a worker reports dropped: that worker is
// late for the job (no more of its tasks until it answers). A worker that fails
// max_task_errors tasks of a job is drained for it; the job fails when no undrained worker is
// left or after max_job_errors errors.
//
// Admission (pool.cpp, coordinator/admission.h): a worker whose numerics fingerprint is not the
// reference (CoordinatorOptions::numerics_fingerprint) is refused: it gets no tasks, is
// logged once with both fingerprints and announced on laof_worker_admission; a job with no
// admitted worker waits like any job without workers, its status saying why.
//
// Test-only faults (coordinator/test_faults.h, LAOF_TEST_COORDINATOR_FAULT, off by default):
// failing dispatches and a slow handling of a batch's last result.
#include <chrono>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "coordinator/job_driver.h"
#include "coordinator/journal.h"
#include "coordinator/scheduler.h"
#include "coordinator/test_faults.h"
#include "io/rate_window.h"
#include "laof/job.pb.h"
#include "sys/signals.h"
#include "transport/origin.h"
#include "transport/topics.h"

namespace laof::service {

struct CoordinatorOptions {
  std::string state_dir;
  // A step later than this names its workers; the shard tasks of a worker that holds them
  // past it go to the job's other workers (and the late one gets no more tasks of the job
  // until it answers).
  std::chrono::milliseconds step_timeout{30000};
  std::chrono::milliseconds worker_timeout{5000};  // no heartbeat for this long: worker lost
  // Task errors one worker may report in one job before it is drained (gets no more tasks of
  // the job); the job fails when every live worker is drained or after max_job_errors errors
  // in all.
  int max_task_errors = 3;
  int max_job_errors = 30;
  int max_jobs = 4;  // jobs running at once
  // The numerics fingerprint workers must announce to get tasks: "" computes this process's
  // own at start (jobs::numerics_fingerprint(): the coordinator runs the same build as its
  // workers), "any" admits every worker, else 64 hex digits (see parse_fingerprint_option).
  std::string numerics_fingerprint;
  // --out-root: the directories job outputs must lie in (job_setup.h check_out_roots); empty:
  // any output directory is accepted (the behaviour before the option). Made absolute at start.
  std::vector<std::string> out_roots;
  // --admin: client ids that may cancel any job; every other client cancels only the jobs it
  // submitted (SubmitMsg.client is the job's owner). Without DDS Security a client id is only a
  // claim any participant can make; with per-client identities (deploy/security/make-pki.sh
  // --clients) the coordinator checks it against the writer's partition.
  std::vector<std::string> admins;
  // --bind-ids: worker status, shard results, submissions and cancels count only when their
  // writer's partition names the id they claim (transport/origin.h; with per-id identities,
  // deploy/security/make-pki.sh --workers / --clients). Off: a writer without such a partition
  // (role-based identities) is taken at its word; one naming another id is refused either way.
  bool bind_ids = false;
};

class Coordinator : public Outbox {
 public:
  Coordinator(const ServiceArgs& args, CoordinatorOptions opt);
  ~Coordinator() override;
  void run(const sys::StopSignals& stop);
  Waitset& waitset() { return ws_; }

  void send_assign(const std::string& worker, const AssignMsg& a) override;
  void send_tensor(const std::string& worker, const TensorHeader& h,
                   const std::vector<std::pair<const float*, uint64_t>>& parts) override;
  int64_t next_attempt() override { return ++attempt_; }

 private:
  using Clock = std::chrono::steady_clock;
  struct Worker {
    WorkerStatusMsg status;
    Clock::time_point last_seen;
    Entity publisher, assign_writer, params_writer;
    bool ready = false;  // both writers matched the worker's readers
  };
  struct Job {
    std::string id, dir, spec_text;
    proto::JobSpec spec;
    JournalState journal_state;
    Journal journal;
    JobStatusMsg status;
    std::unique_ptr<JobDriver> driver;
    Scheduler sched;
    Clock::time_point batch_started, last_late_report;
    // Progress units (steps or tasks) finished per second over the last kRateWindowMs, from
    // the job's start in this process: the status's current samples per second and ETA.
    io::RateWindow rate;
    int64_t rate_progress = 0;  // progress already counted in `rate`
    Clock::time_point last_publish;
    int errors = 0;
    bool has_result = false;
    // Workers that get no tasks of this job (unless no other worker is left): late ones held
    // tasks past the step timeout or dropped an assignment, until they answer again.
    std::set<std::string> late;
    // Task errors by worker (count, last text); drained workers failed max_task_errors tasks
    // of this job and get none of its tasks again.
    std::map<std::string, std::pair<int, std::string>> worker_errors;
    std::set<std::string> drained;
    JobResultMsg result;
  };

  // recovery.cpp: the jobs of the state directory, queued again or published as they ended.
  void recover();
  // The set-up a job gets both when submitted and when recovered: ids, spec, its journal
  // opened for appending, its status (name, kind, total steps; `state`). Throws when the
  // journal cannot be opened.
  std::unique_ptr<Job> new_job(const std::string& id, const std::string& dir, proto::JobSpec spec,
                               std::string spec_text, const std::string& request_id,
                               JobState state);
  // Runs f (the handling of one sample, or one job's part of a tick); an exception is logged
  // and fails the running job `job_id` (if any) with the reason, instead of leaving the loop.
  void guarded(const char* what, const std::string& job_id, const std::function<void()>& f);
  void on_worker_sample(const laof_wire_WorkerStatus& s, const dds_sample_info_t& i);
  // False (and logged, once per writer) when the sample's writer may not speak for `id`
  // (Origins::refusal); `what` names the sample in the log.
  bool from_owner(const Entity& reader, const dds_sample_info_t& i, bool coord,
                  const std::string& id, const char* what);
  void on_submit(const SubmitMsg& m);
  void reject(const SubmitMsg& m, const proto::JobSpec& spec, const std::string& reason);
  void on_cancel(const CancelMsg& m);
  void on_worker(const WorkerStatusMsg& m);
  void on_chunk(const ChunkView& c);
  void lose_worker(const std::string& id, const std::string& why);
  // A worker whose fingerprint is not the reference: kept out of the pool, logged and
  // announced when first seen (or when its reason changes).
  void refuse(const WorkerStatusMsg& m, const std::string& reason);
  void publish_admission(const WorkerStatusMsg& m, const std::string& reason);
  // Why a job gets no tasks when no live worker is admitted: the refused ones and why.
  std::string no_workers_reason() const;
  void tick();
  void start(Job& job);
  void advance(Job& job);
  void end_job(Job& job, JobState state, const std::string& message);
  void publish(Job& job);
  // Counts the job's new progress into its rate and sets samples_per_s and eta_s from it.
  void update_rate(Job& job);
  void job_log(const std::string& job, int level, const std::string& text);
  std::vector<WorkerSlot> live_workers() const;
  // A worker reported a task error of `job`: counts it, drains the worker at its budget and
  // fails the job when no undrained worker is left or the job's budget is spent.
  void task_error(Job& job, const std::string& worker, int64_t task, const std::string& error);
  // The live workers that may get tasks of `job`: not drained, and not late (all undrained
  // live ones if none is left).
  std::vector<WorkerSlot> job_workers(const Job& job) const;
  void send_tasks(Job& job);
  // Past the step timeout: the shard tasks of each worker still holding some go to the job's
  // other workers (none when it is the only one).
  void reassign_late(Job& job);
  bool may_start(const Job& job) const;
  Job* active_job(const std::string& id);

  ServiceArgs args_;
  CoordinatorOptions opt_;
  Participant participant_;
  Topics topics_;
  Entity pub_, sub_, coord_sub_;
  Entity status_writer_, result_writer_, log_writer_;
  Entity submit_reader_, cancel_reader_, worker_reader_, result_reader_;
  Waitset ws_;
  Origins origins_;
  std::set<dds_instance_handle_t> refused_writers_;  // writers whose refusal was logged
  std::map<std::string, Worker> workers_;            // admitted workers
  struct Refused {
    std::string reason;
    Clock::time_point last_seen;
  };
  std::map<std::string, Refused> refused_;  // workers refused admission, by id
  std::string expected_fingerprint_;        // the reference, or "any"
  Entity admission_writer_;
  std::map<dds_instance_handle_t, std::string> worker_instances_;
  std::map<std::string, std::unique_ptr<Job>> jobs_;
  std::map<std::string, std::string> requests_;  // request id -> job id
  std::deque<std::string> queue_;                // queued job ids in order
  std::vector<std::string> active_;              // running job ids, in start order
  int64_t next_seq_ = 1;
  int64_t attempt_ = 0;
  CoordinatorTestFaults faults_;  // test-only (test_faults.h); none unless the variable is set
  int64_t assigns_sent_ = 0;      // send_assign calls, for fail_send:N
};

}  // namespace laof::service
