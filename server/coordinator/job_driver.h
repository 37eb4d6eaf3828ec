#pragma once
// What the coordinator needs from a job type. A job is run as a sequence of batches of tasks
// (task = (job, kind, index)); the coordinator's Scheduler spreads each batch over the live
// workers, the driver sends payloads, assembles results and acts when a batch is complete.
//   training    one batch per optimizer step, task index = step * micro_shards + shard
//               (transport/task_ids.h)
//   evaluation  one batch per distillation step (likewise), then one evaluation task
//   dataset / flow  phases of independent tasks (task_drivers.h)
#include <cstdint>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "laof/job_details.pb.h"
#include "transport/wire.h"

namespace laof::service {

// How a driver reaches a worker (implemented by the coordinator).
class Outbox {
 public:
  virtual ~Outbox() = default;
  virtual void send_assign(const std::string& worker, const AssignMsg& a) = 0;
  virtual void send_tensor(const std::string& worker, const TensorHeader& h,
                           const std::vector<std::pair<const float*, uint64_t>>& parts) = 0;
  virtual int64_t next_attempt() = 0;
};

// A worker reported that a task failed (the message is the worker's exception text).
struct TaskFailed : std::runtime_error {
  TaskFailed(int64_t t, const std::string& msg) : std::runtime_error(msg), task(t) {}
  int64_t task;
};

class JobDriver {
 public:
  virtual ~JobDriver() = default;
  virtual TaskKind task_kind() const = 0;
  virtual std::string stage() const = 0;
  virtual int64_t total() const = 0;     // steps (or tasks) in the job
  virtual int64_t progress() const = 0;  // steps (or tasks) done
  virtual bool finished() const = 0;
  // The next batch of tasks (called when the previous one is complete and !finished()).
  virtual std::vector<int64_t> next_batch() = 0;
  // Sends `tasks` (of the current batch) to `worker`.
  virtual void dispatch(const std::string& worker, const std::vector<int64_t>& tasks,
                        Outbox& out) = 0;
  // One result chunk. Returns the task whose result is now complete, kBatchPart when the
  // chunk completed a part of the batch that is not a task (the range owners' sums of a
  // sharded reduction), or -1. Throws TaskFailed for a worker's error report,
  // std::runtime_error for an invalid chunk.
  static constexpr int64_t kBatchPart = -2;
  virtual int64_t on_chunk(const ChunkView& c) = 0;
  // Whether the batch is complete once every task is (a sharded reduction also waits for
  // every range's sum), and the workers it then waits for.
  virtual bool batch_ready() const { return true; }
  virtual std::vector<std::string> awaiting_from() const { return {}; }
  // Every task of the batch is complete (and batch_ready()). `out` reaches the workers (the
  // range owners' apply).
  virtual void batch_done(Outbox& out) = 0;
  // Before tasks are sent to `workers` (the job's workers now): a sharded reduction gives out
  // its ranges here. Returns the workers whose send threw (the coordinator loses them).
  virtual std::vector<std::string> prepare(const std::vector<std::string>& workers, Outbox& out) {
    (void)workers;
    (void)out;
    return {};
  }
  // A worker left the pool. True: the batch in flight cannot complete (a range owner was lost:
  // the driver rolls back) and is started again.
  virtual bool worker_lost(const std::string& worker) {
    (void)worker;
    return false;
  }
  // The job ends (done, failed or cancelled): tell the workers what they may forget.
  virtual void end(Outbox& out) { (void)out; }
  // When finished(): the result (final checkpoint written, SHA-256 computed); its
  // details_json is left to the coordinator, which writes details() (and what it adds).
  virtual JobResultMsg finish() = 0;
  // After finish(): what the job measured and counted (proto/laof/job_details.proto).
  virtual proto::JobDetails details() const = 0;
  // Batches are optimizer steps (progress = steps; late reports name the step) rather than
  // independent tasks (progress published per task).
  virtual bool stepwise() const { return false; }
  // Progress figures for the status topic.
  virtual float loss() const { return 0.f; }
  virtual double samples_per_unit() const { return 0.0; }
  // Journal line for a completed batch, "" for none.
  virtual std::string batch_record() const { return ""; }
};

}  // namespace laof::service
