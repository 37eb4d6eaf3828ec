#pragma once
// C++ mirrors of the IDL types (idl/laof_service.idl), conversion from received C samples,
// writing from C++ values, and validation of everything that arrives. Nothing received is
// trusted: ids, counts and sizes are checked before anything is allocated from them.
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "laof_service.h"
#include "transport/dds.h"
#include "transport/wire_enums.h"

namespace laof::service {

inline constexpr size_t kMaxIdLength = 128;
inline constexpr size_t kMaxSpecLength = 1 << 20;                // 1 MiB of protobuf text
inline constexpr uint64_t kChunkFloats = 256 * 1024;             // 1 MiB per tensor chunk
inline constexpr uint64_t kMaxTensorFloats = uint64_t{1} << 28;  // 1 GiB per tensor
inline constexpr size_t kMaxTasksPerAssign = 1 << 16;
inline constexpr size_t kMaxMetrics = 64;
inline constexpr size_t kMaxRanges = 1024;  // reduce_ranges (compute/jobs/job_spec.cpp)

struct SubmitMsg {
  std::string request_id, client, spec_text;
};
struct CancelMsg {
  std::string job_id, client;
};
struct JobStatusMsg {
  std::string job_id, request_id, name;
  JobKind kind = JobKind::kNone;
  JobState state = JobState::kQueued;
  std::string stage;
  int64_t step = 0, total = 0;
  float loss = 0.f;
  double samples_per_s = 0.0, eta_s = 0.0;
  std::string message, waiting_for;
  int64_t updated_ms = 0;
  std::string owner;  // the client id that submitted the job ("" for jobs journalled before)
};
struct JobResultMsg {
  std::string job_id;
  JobState state = JobState::kDone;
  int64_t steps = 0;
  float final_loss = 0.f;
  std::string params_sha256, checkpoint, details_json;
};
struct WorkerStatusMsg {
  std::string worker_id, host;
  int32_t pid = 0, threads = 0;
  WorkerState state = WorkerState::kIdle;
  std::string job_id;
  int64_t tasks_done = 0, updated_ms = 0;
  std::string numerics_fingerprint;  // jobs/numerics_fingerprint.h; "" from a worker without one
  // Throughput: rates over the last kRateWindowMs (rate_window.h), byte totals since start.
  double shards_per_s = 0.0, mean_shard_ms = 0.0;
  uint64_t bytes_in = 0, bytes_out = 0;
  double bytes_in_per_s = 0.0, bytes_out_per_s = 0.0;
};
// The coordinator's decision on a worker (laof_worker_admission).
struct AdmissionMsg {
  std::string worker_id;
  bool admitted = false;
  std::string fingerprint, expected, reason;
  int64_t updated_ms = 0;
};
struct AssignMsg {
  std::string worker_id, job_id;
  TaskKind kind = TaskKind::kTrainShard;
  int64_t step = 0, attempt = 0;
  std::vector<int64_t> tasks;
  std::string spec_text;
  uint64_t param_floats = 0, buffer_floats = 0;
  // The sharded reduction (reduce_ranges > 1, issue 14): the ownership epoch, range r's
  // owner, and (apply_ranges) the step's global gradient norm. Empty owners: the star.
  int64_t epoch = 0;
  std::vector<std::string> owners;
  double grad_norm = 0.0;
};
// A received tensor chunk: the header copied, the data still pointing into the sample.
struct ChunkView {
  std::string job_id, worker_id;
  int64_t step = 0, attempt = 0, task = 0;
  uint32_t chunk = 0, n_chunks = 0;
  uint64_t offset = 0, total_floats = 0;
  std::vector<double> metrics;
  double params_transfer_s = 0.0, compute_ms = 0.0;  // shard results, chunk 0 (0: unknown)
  std::string error;
  const float* data = nullptr;
  uint64_t n = 0;
  int32_t range = -1;  // the sharded reduction: the range this tensor is about (-1: none)
};
struct LogMsg {
  std::string job_id, source;
  int64_t time_ms = 0;
  int32_t level = 0;
  std::string text;
};

// An enum field of a C sample as the C++ enum, and back. The bytes are copied as an int32:
// a received value outside the enum is kept (for validate() to reject it by name) without
// ever being held in the C enum type, whose out-of-range values C++ does not define.
template <class E, class C>
E enum_from_wire(const C& field) {
  static_assert(sizeof(C) == sizeof(int32_t));
  int32_t v = 0;
  std::memcpy(&v, &field, sizeof v);
  return static_cast<E>(v);
}
template <class C>
void set_wire_enum(C& field, int32_t value) {
  static_assert(sizeof(C) == sizeof(int32_t));
  std::memcpy(&field, &value, sizeof value);
}
template <class C, class E>
void enum_to_wire(C& field, E e) {
  set_wire_enum(field, static_cast<int32_t>(e));
}

SubmitMsg from_wire(const laof_wire_Submit& s);
CancelMsg from_wire(const laof_wire_Cancel& s);
JobStatusMsg from_wire(const laof_wire_JobStatus& s);
JobResultMsg from_wire(const laof_wire_JobResult& s);
WorkerStatusMsg from_wire(const laof_wire_WorkerStatus& s);
AdmissionMsg from_wire(const laof_wire_WorkerAdmission& s);
AssignMsg from_wire(const laof_wire_Assign& s);
ChunkView from_wire(const laof_wire_TensorChunk& s);
ChunkView from_wire(const laof_wire_RangeChunk& s);
LogMsg from_wire(const laof_wire_LogLine& s);

void write_msg(const Entity& w, const SubmitMsg& m);
void write_msg(const Entity& w, const CancelMsg& m);
void write_msg(const Entity& w, const JobStatusMsg& m);
void write_msg(const Entity& w, const JobResultMsg& m);
void write_msg(const Entity& w, const WorkerStatusMsg& m);
void write_msg(const Entity& w, const AdmissionMsg& m);
void write_msg(const Entity& w, const AssignMsg& m);
void write_msg(const Entity& w, const LogMsg& m);
// Marks a keyed instance gone (a worker leaving, a job removed).
void dispose_worker(const Entity& w, const std::string& worker_id);
void dispose_admission(const Entity& w, const std::string& worker_id);
// Disposes and unregisters the RangeChunk instances of (job, range, epoch), chunks
// [0, n_chunks): an owner that gives a range up frees the writer's (and the readers') copies.
void dispose_range(const Entity& w, const std::string& job_id, int32_t range, int64_t epoch,
                   uint32_t n_chunks);

// Header of a tensor sent in chunks; data = concatenated parts.
struct TensorHeader {
  std::string job_id, worker_id;
  int64_t step = 0, attempt = 0, task = -1;
  std::vector<double> metrics;  // sent in chunk 0: the shard's scalar metrics
  std::string error;            // non-empty: no data, the task failed
  // Sent in chunk 0 of a training / distillation shard result, on the worker's clock (0:
  // unknown): the transfer of the step's parameters (s) and the shard's compute time (ms).
  double params_transfer_s = 0.0, compute_ms = 0.0;
  int32_t range = -1;  // the sharded reduction's range (TensorChunk.range; RangeChunk's key)
};
// The error text of a task whose assignment the worker dropped without running it (its
// parameters never arrived) starts with this: the coordinator sends the task elsewhere
// without counting an error against the worker.
inline constexpr const char kAssignmentDropped[] = "assignment dropped: ";
// Writes `n` floats as ceil(n / kChunkFloats) chunks (at least one), parts concatenated
// without copying more than one chunk at a time. Returns the number of chunks.
uint32_t write_tensor(const Entity& w, const TensorHeader& h,
                      const std::vector<std::pair<const float*, uint64_t>>& parts);
// The same as RangeChunk samples (laof_param_range): one keyed instance per chunk.
uint32_t write_range_tensor(const Entity& w, const TensorHeader& h,
                            const std::vector<std::pair<const float*, uint64_t>>& parts);

// Validation: "" if fine, else the reason. ids: 1..kMaxIdLength of [A-Za-z0-9_.:-]; enum
// fields: a value of the enum (check_enum, wire_enums.h).
std::string check_id(const std::string& id, const char* what);
std::string validate(const SubmitMsg& m);
std::string validate(const CancelMsg& m);
std::string validate(const JobStatusMsg& m);
std::string validate(const JobResultMsg& m);
// A worker status also needs a numerics fingerprint of the form jobs::is_fingerprint, or none.
std::string validate(const WorkerStatusMsg& m);
std::string validate(const AdmissionMsg& m);
std::string validate(const AssignMsg& m);
// Chunk header against the tensor size the receiver expects (expected_total).
std::string validate(const ChunkView& c, uint64_t expected_total);

uint32_t chunks_for(uint64_t total_floats);

// Collects the chunks of one tensor; sizes checked by validate() before add().
class TensorAssembly {
 public:
  TensorAssembly() = default;
  explicit TensorAssembly(uint64_t total_floats);
  // Copies the chunk in; false if it was a duplicate. The view must have passed validate().
  bool add(const ChunkView& c);
  bool complete() const { return received_ == n_chunks_; }
  uint64_t total() const { return data_.size(); }
  const std::vector<float>& data() const { return data_; }
  std::vector<float>& data() { return data_; }
  std::vector<double> metrics;                       // chunk 0's
  double params_transfer_s = 0.0, compute_ms = 0.0;  // chunk 0's

 private:
  std::vector<float> data_;
  std::vector<bool> have_;
  uint32_t n_chunks_ = 0, received_ = 0;
};

int64_t now_ms();  // wall clock, ms since the epoch

}  // namespace laof::service
