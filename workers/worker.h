#pragma once
// The worker: announces itself (laof_worker_status: id, host, pid, threads and its numerics
// fingerprint, computed at start -- jobs/numerics_fingerprint.h -- so that the coordinator
// admits only workers that compute its bits; and its throughput: shards per second and their
// mean compute time over the last 30 s, tensor bytes in and out; a heartbeat every second
// from its own thread), takes
// assignments and parameters from its own partition, runs the tasks with the compute library -- up
// to `threads` tasks side by side, one thread each -- and returns each task's result in chunks.
// Stateless apart from a cache of built models, so workers can join and leave between steps.
//
// Task kinds (TaskKind, transport/wire_enums.h): train_shard (Trainer::shard_gradient of (step,
// shard), after the parameters of the step have arrived); distill_shard
// (jobs::Distiller::shard_gradient of an evaluation job's stage 2, after the policy's parameters
// have arrived; the frozen IDM is read from the job's stage-1 checkpoint once); evaluate (the rest
// of an evaluation job, on every thread); flow_part, flow_merge, dataset_episodes, dataset_merge
// (jobs/task_specs.h: outputs written to the shared dataset directory, no parameters);
// ppo_rollout, ppo_shard, ppo_eval (a PPO job's rollout groups, update micro-shards and greedy
// evaluation groups, server/coordinator/ppo_driver.h: parameters and inputs in, results out).
// Assignments run one at a time in arrival order, whatever job they belong to.
//
// Training jobs with reduce_ranges > 1 (the sharded reduction, issue 14; range_owner.h): a
// shard assignment names the ranges' owners; the parameters come from them (laof_param_range,
// read in "<ns>.peer.*"), only the buffers from the coordinator. The shard's statistics and
// metrics go to the coordinator, range r of its gradient to r's owner. Range commands
// (own_ranges, apply_ranges, release_ranges), handed-over states and gradient slices are
// handled as they arrive, between assignments, by this worker's RangeOwner.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "io/rate_window.h"
#include "jobs/job_spec.h"
#include "jobs/latent_policy.h"
#include "jobs/ppo_job.h"
#include "range_owner.h"
#include "sys/signals.h"
#include "transport/topics.h"
#include "transport/wire.h"

namespace laof::service {

struct WorkerOptions {
  std::string id;
  int threads = 1;
  // An assignment whose parameters are not complete this long after it arrived is dropped.
  std::chrono::milliseconds params_timeout{60000};
};

// Test-only fault injection (the cluster tests of issue 14), read from the environment
// variable LAOF_TEST_FAULT at start; the worker logs a warning when one is set:
//   fail       every assignment fails at once, with an error text ending in a newline (as
//              OpenCV's do): a host that cannot run the job's tasks (no dataset mount, ...)
//   hang       every assignment blocks for good while the heartbeat goes on (a hung compute)
//   no_params  parameter chunks are ignored, so shard assignments wait for parameters that
//              never arrive (a broken data path to this worker)
enum class TestFault { kNone, kFail, kHang, kNoParams };
TestFault test_fault_from_env();

class Worker {
 public:
  Worker(const ServiceArgs& args, WorkerOptions opt);
  ~Worker();
  void run(const sys::StopSignals& stop);
  Waitset& waitset() { return ws_; }

 private:
  struct Pending {
    AssignMsg assign;
    std::chrono::steady_clock::time_point received;
    bool seen_after_busy = false;  // taken from a backlog (arrival time unknown)
  };
  void heartbeat_loop();
  void set_state(WorkerState state, const std::string& job);
  void on_params(const ChunkView& c);
  // A chunk of a range's parameters from its owner (laof_param_range).
  void on_param_range(const ChunkView& c);
  // Whether the parameters of a sharded-reduction assignment are all in (every range at the
  // assignment's epoch and step, the buffers if any), or superseded (a range is past it).
  enum class RangeParams { kWait, kReady, kSuperseded };
  RangeParams range_params(const AssignMsg& a) const;
  // params (from the ranges) | buffers (`buffers`, from the coordinator) of `a`.
  std::vector<float> gather_range_params(const AssignMsg& a, const std::vector<float>& buffers);
  // The writer of gradient slices to `owner`, created on first use and matched to the owner's
  // reader within a deadline (throws naming the owner).
  const Entity& grad_writer(const std::string& owner);
  void count_bytes_out(uint64_t bytes);
  // This worker's RangeOwner, its sends bound to this worker's writers and byte counters.
  RangeOwner make_owner();
  // Tells the coordinator that `a` was dropped unrun (an error result per task).
  void report_dropped(const AssignMsg& a);
  // params_transfer_s: how long the parameters took to arrive, on this worker's clock (0:
  // unknown); reported with each shard result.
  void execute(const AssignMsg& a, std::vector<float>& tensor, double params_transfer_s);
  // train_shard / distill_shard: the shard gradients of the assignment's tasks.
  void execute_shards(const AssignMsg& a, std::vector<float>& tensor, double params_transfer_s);
  void execute_tasks(const AssignMsg& a);
  // evaluate_rollout: groups of stage-3 rollouts with the distilled policy and the decoder
  // the job's evaluate task wrote; metrics = {steps, returns..., successes...}.
  void execute_rollouts(const AssignMsg& a);
  // ppo_rollout / ppo_shard / ppo_eval: tensor = parameters | the tasks' inputs
  // (transport/ppo_inputs.h).
  void execute_ppo(const AssignMsg& a, std::vector<float>& tensor, double params_transfer_s);
  // task(h) for every task of `a` on up to `threads` threads (nn::parallel_for), h the task's
  // result header; it sends the result. A task that throws is answered with an error result
  // (its text; no data) and the first error is logged. Counts every task in tasks_done.
  void run_tasks(const AssignMsg& a, int threads, const std::function<void(TensorHeader&)>& task);
  struct CachedRun;
  CachedRun& cached_run(const AssignMsg& a);
  void log(const std::string& job, int level, const std::string& text);

  ServiceArgs args_;
  WorkerOptions opt_;
  TestFault fault_ = TestFault::kNone;
  Participant participant_;
  Topics topics_;
  Entity pub_, coord_pub_, own_sub_;
  Entity status_writer_, result_writer_, log_writer_;
  Entity assign_reader_, params_reader_;
  // The sharded reduction: this worker's ranges' parameters (published in "<ns>.peer.<id>"),
  // everyone's (read in "<ns>.peer.*"), slices for the ranges it owns (in "<ns>.w.<id>"), and
  // one slice writer per owner it sends to.
  Entity peer_pub_, peer_sub_, param_range_writer_, param_range_reader_, grad_reader_;
  struct GradWriter {
    Entity publisher, writer;
  };
  std::map<std::string, GradWriter> grad_writers_;
  static constexpr size_t kMaxGradWriters = 4096;
  RangeOwner owner_;
  struct PeerRange {
    int64_t epoch = 0, step = 0;
    TensorAssembly tensor;
  };
  std::map<std::pair<std::string, int>, PeerRange> peer_params_;  // (job, range): the newest
  Waitset ws_;
  std::deque<Pending> pending_;
  bool ran_since_wait_ = false;  // an assignment ran since the loop last waited for samples
  bool backlog_ = false;         // the samples being taken may have waited while an assignment ran
  // Parameters being received, by (job, step, attempt).
  struct Incoming {
    TensorAssembly tensor;
    std::chrono::steady_clock::time_point first;
    int64_t complete_ns = 0;
    bool seen_after_busy = false;  // first chunk taken from a backlog
  };
  std::map<std::tuple<std::string, int64_t, int64_t>, Incoming> incoming_;
  // Built models of the most recent training / evaluation jobs (several jobs may be
  // interleaved); for an evaluation job, run holds the frozen stage-1 model and dist the
  // policy being distilled.
  struct CachedRun {
    std::string job, spec;
    std::unique_ptr<jobs::TrainingRun> run;
    std::unique_ptr<jobs::Distiller> dist;
    std::unique_ptr<jobs::PpoContext> ppo;  // a ppo job: the dataset, settings, environments
    std::unique_ptr<jobs::PpoModel> ppo_model;
  };
  // More than the coordinator runs at once (CoordinatorOptions::max_jobs, default 4): the jobs'
  // steps reach a worker round robin, so a smaller LRU cache misses on every assignment and
  // rebuilds the model and re-reads the dataset each time (the demo's four jobs once ran at
  // 75 samples/s each that way). Each entry holds its own copy of the dataset: with the demo's four
  // fish jobs the largest worker peaked at 491 MB.
  static constexpr size_t kCachedRuns = 8;
  std::deque<CachedRun> cache_;
  std::mutex status_mu_;
  WorkerStatusMsg status_;
  // Throughput announced with every status (rate_window.h), under status_mu_: shard tasks
  // finished (amount 1, duration their compute ms), tensor payload bytes received and sent.
  io::RateWindow shards_meter_, in_meter_, out_meter_;
  void count_shard(double compute_ms, uint64_t bytes_sent);
  void count_bytes_in(uint64_t bytes);
  // Writes the meters' current values into status_ (status_mu_ held).
  void refresh_throughput();
  std::atomic<bool> stop_heartbeat_{false};
  std::thread heartbeat_;
};

}  // namespace laof::service
