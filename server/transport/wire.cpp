#include "transport/wire.h"

#include <algorithm>
#include <chrono>

#include "jobs/numerics_fingerprint.h"

namespace laof::service {

SubmitMsg from_wire(const laof_wire_Submit& s) {
  return {str(s.request_id), str(s.client), str(s.spec_text)};
}
CancelMsg from_wire(const laof_wire_Cancel& s) {
  return {str(s.job_id), str(s.client)};
}
JobStatusMsg from_wire(const laof_wire_JobStatus& s) {
  JobStatusMsg m;
  m.job_id = str(s.job_id);
  m.request_id = str(s.request_id);
  m.name = str(s.name);
  m.kind = enum_from_wire<JobKind>(s.kind);
  m.state = enum_from_wire<JobState>(s.state);
  m.stage = str(s.stage);
  m.step = s.step;
  m.total = s.total;
  m.loss = s.loss;
  m.samples_per_s = s.samples_per_s;
  m.eta_s = s.eta_s;
  m.message = str(s.message);
  m.waiting_for = str(s.waiting_for);
  m.updated_ms = s.updated_ms;
  m.owner = str(s.owner);
  return m;
}
JobResultMsg from_wire(const laof_wire_JobResult& s) {
  return {str(s.job_id),
          enum_from_wire<JobState>(s.state),
          s.steps,
          s.final_loss,
          str(s.params_sha256),
          str(s.checkpoint),
          str(s.details_json)};
}
WorkerStatusMsg from_wire(const laof_wire_WorkerStatus& s) {
  WorkerStatusMsg m;
  m.worker_id = str(s.worker_id);
  m.host = str(s.host);
  m.pid = s.pid;
  m.threads = s.threads;
  m.state = enum_from_wire<WorkerState>(s.state);
  m.job_id = str(s.job_id);
  m.tasks_done = s.tasks_done;
  m.updated_ms = s.updated_ms;
  m.numerics_fingerprint = str(s.numerics_fingerprint);
  // Only shown, never used for decisions: a rate that is negative or not finite reads as 0.
  auto rate = [](double v) { return v >= 0.0 && v < 1e18 ? v : 0.0; };
  m.shards_per_s = rate(s.shards_per_s);
  m.mean_shard_ms = rate(s.mean_shard_ms);
  m.bytes_in = s.bytes_in;
  m.bytes_out = s.bytes_out;
  m.bytes_in_per_s = rate(s.bytes_in_per_s);
  m.bytes_out_per_s = rate(s.bytes_out_per_s);
  return m;
}
AdmissionMsg from_wire(const laof_wire_WorkerAdmission& s) {
  return {str(s.worker_id), s.admitted,    str(s.fingerprint),
          str(s.expected),  str(s.reason), s.updated_ms};
}
AssignMsg from_wire(const laof_wire_Assign& s) {
  AssignMsg m;
  m.worker_id = str(s.worker_id);
  m.job_id = str(s.job_id);
  m.kind = enum_from_wire<TaskKind>(s.kind);
  m.step = s.step;
  m.attempt = s.attempt;
  const size_t n = std::min<size_t>(s.tasks._length, kMaxTasksPerAssign + 1);
  if (s.tasks._buffer != nullptr) m.tasks.assign(s.tasks._buffer, s.tasks._buffer + n);
  m.spec_text = str(s.spec_text);
  m.param_floats = s.param_floats;
  m.buffer_floats = s.buffer_floats;
  m.epoch = s.epoch;
  const size_t no = std::min<size_t>(s.owners._length, kMaxRanges + 1);
  if (s.owners._buffer != nullptr)
    for (size_t i = 0; i < no; ++i) m.owners.push_back(str(s.owners._buffer[i]));
  m.grad_norm = s.grad_norm;
  return m;
}
namespace {
// TensorChunk and RangeChunk have the same fields (RangeChunk keys three of them).
template <class S>
ChunkView chunk_from_wire(const S& s) {
  ChunkView c;
  c.job_id = str(s.job_id);
  c.worker_id = str(s.worker_id);
  c.step = s.step;
  c.attempt = s.attempt;
  c.task = s.task;
  c.chunk = s.chunk;
  c.n_chunks = s.n_chunks;
  c.offset = s.offset;
  c.total_floats = s.total_floats;
  const size_t nm = std::min<size_t>(s.metrics._length, kMaxMetrics + 1);
  if (s.metrics._buffer != nullptr) c.metrics.assign(s.metrics._buffer, s.metrics._buffer + nm);
  c.params_transfer_s = s.params_transfer_s;
  c.compute_ms = s.compute_ms;
  c.error = str(s.error);
  c.data = s.data._buffer;
  c.n = s.data._buffer != nullptr ? s.data._length : 0;
  c.range = s.range;
  return c;
}
}  // namespace
ChunkView from_wire(const laof_wire_TensorChunk& s) {
  return chunk_from_wire(s);
}
ChunkView from_wire(const laof_wire_RangeChunk& s) {
  return chunk_from_wire(s);
}
LogMsg from_wire(const laof_wire_LogLine& s) {
  return {str(s.job_id), str(s.source), s.time_ms, s.level, str(s.text)};
}

void write_msg(const Entity& w, const SubmitMsg& m) {
  laof_wire_Submit s{cstr(m.request_id), cstr(m.client), cstr(m.spec_text)};
  write(w, &s, "submit");
}
void write_msg(const Entity& w, const CancelMsg& m) {
  laof_wire_Cancel s{cstr(m.job_id), cstr(m.client)};
  write(w, &s, "cancel");
}
void write_msg(const Entity& w, const JobStatusMsg& m) {
  laof_wire_JobStatus s{};
  s.job_id = cstr(m.job_id);
  s.request_id = cstr(m.request_id);
  s.name = cstr(m.name);
  enum_to_wire(s.kind, m.kind);
  enum_to_wire(s.state, m.state);
  s.stage = cstr(m.stage);
  s.step = m.step;
  s.total = m.total;
  s.loss = m.loss;
  s.samples_per_s = m.samples_per_s;
  s.eta_s = m.eta_s;
  s.message = cstr(m.message);
  s.waiting_for = cstr(m.waiting_for);
  s.updated_ms = m.updated_ms;
  s.owner = cstr(m.owner);
  write(w, &s, "job status");
}
void write_msg(const Entity& w, const JobResultMsg& m) {
  laof_wire_JobResult s{};
  s.job_id = cstr(m.job_id);
  enum_to_wire(s.state, m.state);
  s.steps = m.steps;
  s.final_loss = m.final_loss;
  s.params_sha256 = cstr(m.params_sha256);
  s.checkpoint = cstr(m.checkpoint);
  s.details_json = cstr(m.details_json);
  write(w, &s, "job result");
}
void write_msg(const Entity& w, const WorkerStatusMsg& m) {
  laof_wire_WorkerStatus s{};
  s.worker_id = cstr(m.worker_id);
  s.host = cstr(m.host);
  s.pid = m.pid;
  s.threads = m.threads;
  enum_to_wire(s.state, m.state);
  s.job_id = cstr(m.job_id);
  s.tasks_done = m.tasks_done;
  s.updated_ms = m.updated_ms;
  s.numerics_fingerprint = cstr(m.numerics_fingerprint);
  s.shards_per_s = m.shards_per_s;
  s.mean_shard_ms = m.mean_shard_ms;
  s.bytes_in = m.bytes_in;
  s.bytes_out = m.bytes_out;
  s.bytes_in_per_s = m.bytes_in_per_s;
  s.bytes_out_per_s = m.bytes_out_per_s;
  write(w, &s, "worker status");
}
void write_msg(const Entity& w, const AdmissionMsg& m) {
  laof_wire_WorkerAdmission s{cstr(m.worker_id), m.admitted,     cstr(m.fingerprint),
                              cstr(m.expected),  cstr(m.reason), m.updated_ms};
  write(w, &s, "worker admission");
}
void write_msg(const Entity& w, const AssignMsg& m) {
  laof_wire_Assign s{};
  s.worker_id = cstr(m.worker_id);
  s.job_id = cstr(m.job_id);
  enum_to_wire(s.kind, m.kind);
  s.step = m.step;
  s.attempt = m.attempt;
  s.tasks._length = s.tasks._maximum = static_cast<uint32_t>(m.tasks.size());
  s.tasks._buffer = const_cast<int64_t*>(m.tasks.data());
  s.tasks._release = false;
  s.spec_text = cstr(m.spec_text);
  s.param_floats = m.param_floats;
  s.buffer_floats = m.buffer_floats;
  s.epoch = m.epoch;
  std::vector<char*> owners;
  for (const std::string& o : m.owners) owners.push_back(cstr(o));
  s.owners._length = s.owners._maximum = static_cast<uint32_t>(owners.size());
  s.owners._buffer = owners.data();
  s.owners._release = false;
  s.grad_norm = m.grad_norm;
  write(w, &s, "assign");
}
void write_msg(const Entity& w, const LogMsg& m) {
  laof_wire_LogLine s{cstr(m.job_id), cstr(m.source), m.time_ms, m.level, cstr(m.text)};
  write(w, &s, "log");
}
void dispose_worker(const Entity& w, const std::string& worker_id) {
  laof_wire_WorkerStatus s{};
  const std::string empty;
  s.worker_id = cstr(worker_id);
  s.host = s.job_id = s.numerics_fingerprint = cstr(empty);
  check(dds_dispose(w.get(), &s), "dds_dispose(worker status)");
}
void dispose_admission(const Entity& w, const std::string& worker_id) {
  laof_wire_WorkerAdmission s{};
  const std::string empty;
  s.worker_id = cstr(worker_id);
  s.fingerprint = s.expected = s.reason = cstr(empty);
  check(dds_dispose(w.get(), &s), "dds_dispose(worker admission)");
}

void dispose_range(const Entity& w, const std::string& job_id, int32_t range, int64_t epoch,
                   uint32_t n_chunks) {
  laof_wire_RangeChunk s{};
  const std::string empty;
  s.job_id = cstr(job_id);
  s.range = range;
  s.attempt = epoch;
  s.worker_id = s.error = cstr(empty);
  for (uint32_t c = 0; c < n_chunks; ++c) {
    s.chunk = c;
    check(dds_dispose(w.get(), &s), "dds_dispose(range chunk)");
    check(dds_unregister_instance(w.get(), &s), "dds_unregister_instance(range chunk)");
  }
}

uint32_t chunks_for(uint64_t total_floats) {
  return static_cast<uint32_t>(
      std::max<uint64_t>(1, (total_floats + kChunkFloats - 1) / kChunkFloats));
}

namespace {
template <class S>
uint32_t write_chunks(const Entity& w, const TensorHeader& h,
                      const std::vector<std::pair<const float*, uint64_t>>& parts) {
  uint64_t total = 0;
  for (const auto& p : parts) total += p.second;
  if (!h.error.empty()) total = 0;
  const uint32_t n_chunks = chunks_for(total);
  std::vector<float> staging;
  S s{};
  s.job_id = cstr(h.job_id);
  s.worker_id = cstr(h.worker_id);
  s.step = h.step;
  s.attempt = h.attempt;
  s.task = h.task;
  s.n_chunks = n_chunks;
  s.total_floats = total;
  s.error = cstr(h.error);
  s.range = h.range;
  size_t part = 0;
  uint64_t part_off = 0;
  for (uint32_t c = 0; c < n_chunks; ++c) {
    const uint64_t off = uint64_t{c} * kChunkFloats;
    const uint64_t len = std::min(kChunkFloats, total - std::min(total, off));
    // Point straight into the part when the chunk lies inside one part, else stage it.
    const float* ptr = nullptr;
    while (part < parts.size() && part_off >= parts[part].second) {
      ++part;
      part_off = 0;
    }
    if (len > 0 && part < parts.size() && parts[part].second - part_off >= len) {
      ptr = parts[part].first + part_off;
      part_off += len;
    } else if (len > 0) {
      staging.resize(len);
      uint64_t got = 0;
      while (got < len && part < parts.size()) {
        const uint64_t take = std::min(len - got, parts[part].second - part_off);
        std::copy_n(parts[part].first + part_off, take, staging.data() + got);
        got += take;
        part_off += take;
        if (part_off >= parts[part].second) {
          ++part;
          part_off = 0;
        }
      }
      ptr = staging.data();
    }
    s.chunk = c;
    s.offset = off;
    s.data._buffer = const_cast<float*>(ptr);
    s.data._length = s.data._maximum = static_cast<uint32_t>(len);
    s.data._release = false;
    if (c == 0) {
      s.metrics._buffer = const_cast<double*>(h.metrics.data());
      s.metrics._length = s.metrics._maximum = static_cast<uint32_t>(h.metrics.size());
      s.params_transfer_s = h.params_transfer_s;
      s.compute_ms = h.compute_ms;
    } else {
      s.metrics._buffer = nullptr;
      s.metrics._length = s.metrics._maximum = 0;
      s.params_transfer_s = s.compute_ms = 0.0;
    }
    s.metrics._release = false;
    write(w, &s, "tensor chunk");
  }
  return n_chunks;
}
}  // namespace

uint32_t write_tensor(const Entity& w, const TensorHeader& h,
                      const std::vector<std::pair<const float*, uint64_t>>& parts) {
  return write_chunks<laof_wire_TensorChunk>(w, h, parts);
}
uint32_t write_range_tensor(const Entity& w, const TensorHeader& h,
                            const std::vector<std::pair<const float*, uint64_t>>& parts) {
  return write_chunks<laof_wire_RangeChunk>(w, h, parts);
}

std::string check_id(const std::string& id, const char* what) {
  if (id.empty()) return std::string(what) + " is empty";
  if (id.size() > kMaxIdLength)
    return std::string(what) + " is longer than " + std::to_string(kMaxIdLength) + " characters";
  for (char ch : id) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                    (ch >= '0' && ch <= '9') || ch == '_' || ch == '-' || ch == '.' || ch == ':';
    if (!ok)
      return std::string(what) + " '" + id.substr(0, 32) +
             "' has characters outside [A-Za-z0-9_.:-]";
  }
  return "";
}

std::string validate(const SubmitMsg& m) {
  if (auto e = check_id(m.request_id, "request id"); !e.empty()) return e;
  if (m.spec_text.size() > kMaxSpecLength) return "job spec is larger than 1 MiB";
  if (m.client.size() > 1024) return "client name is too long";
  return "";
}
std::string validate(const CancelMsg& m) {
  if (auto e = check_id(m.job_id, "job id"); !e.empty()) return e;
  if (m.client.size() > 1024) return "client name is too long";
  return "";
}
std::string validate(const JobStatusMsg& m) {
  if (auto e = check_id(m.job_id, "job id"); !e.empty()) return e;
  if (auto e = check_enum(m.kind, "job status " + m.job_id + ": kind"); !e.empty()) return e;
  return check_enum(m.state, "job status " + m.job_id + ": state");
}
std::string validate(const JobResultMsg& m) {
  if (auto e = check_id(m.job_id, "job id"); !e.empty()) return e;
  return check_enum(m.state, "job result " + m.job_id + ": state");
}
std::string validate(const WorkerStatusMsg& m) {
  if (auto e = check_id(m.worker_id, "worker id"); !e.empty()) return e;
  if (auto e = check_enum(m.state, "worker " + m.worker_id + ": state"); !e.empty()) return e;
  if (m.threads < 1 || m.threads > 1024)
    return "worker " + m.worker_id + " announces " + std::to_string(m.threads) + " threads";
  if (!m.numerics_fingerprint.empty() && !jobs::is_fingerprint(m.numerics_fingerprint))
    return "worker " + m.worker_id + " announces a numerics fingerprint that is not 64 hex digits";
  return "";
}
std::string validate(const AdmissionMsg& m) {
  return check_id(m.worker_id, "worker id");
}
std::string validate(const AssignMsg& m) {
  if (auto e = check_id(m.job_id, "job id"); !e.empty()) return e;
  if (auto e = check_enum(m.kind, "assignment of job " + m.job_id + ": kind"); !e.empty()) return e;
  if (m.tasks.empty() || m.tasks.size() > kMaxTasksPerAssign)
    return "assignment has no or too many tasks";
  if (m.spec_text.size() > kMaxSpecLength) return "assignment spec is larger than 1 MiB";
  if (m.param_floats + m.buffer_floats > kMaxTensorFloats) return "assignment tensor too large";
  for (int64_t t : m.tasks)
    if (t < 0) return "assignment has a negative task index";
  if (m.owners.size() > kMaxRanges) return "assignment names more than 1024 range owners";
  for (const std::string& o : m.owners)
    if (auto e = check_id(o, "range owner"); !e.empty()) return e;
  if (range_command(m.kind)) {
    if (m.owners.empty()) return "range command without range owners";
    for (int64_t t : m.tasks)
      if (t >= static_cast<int64_t>(m.owners.size()) ||
          m.owners[static_cast<size_t>(t)] != m.worker_id)
        return "range command for range " + std::to_string(t) + ", which is not " + m.worker_id +
               "'s";
  }
  return "";
}
std::string validate(const ChunkView& c, uint64_t expected_total) {
  if (!c.error.empty()) return "";  // an error report carries no data
  if (c.total_floats != expected_total)
    return "tensor of " + std::to_string(c.total_floats) + " floats, expected " +
           std::to_string(expected_total);
  if (c.n_chunks != chunks_for(expected_total))
    return "tensor in " + std::to_string(c.n_chunks) + " chunks, expected " +
           std::to_string(chunks_for(expected_total));
  if (c.chunk >= c.n_chunks) return "chunk index " + std::to_string(c.chunk) + " out of range";
  const uint64_t off = uint64_t{c.chunk} * kChunkFloats;
  const uint64_t len = std::min(kChunkFloats, expected_total - std::min(expected_total, off));
  if (c.offset != off || c.n != len)
    return "chunk " + std::to_string(c.chunk) + " covers [" + std::to_string(c.offset) + ", +" +
           std::to_string(c.n) + "), expected [" + std::to_string(off) + ", +" +
           std::to_string(len) + ")";
  if (c.metrics.size() > kMaxMetrics) return "too many metrics in chunk";
  return "";
}

TensorAssembly::TensorAssembly(uint64_t total_floats)
    : data_(total_floats),
      have_(chunks_for(total_floats), false),
      n_chunks_(chunks_for(total_floats)) {}

bool TensorAssembly::add(const ChunkView& c) {
  if (c.chunk >= n_chunks_ || have_[c.chunk]) return false;
  if (c.n > 0) std::copy_n(c.data, c.n, data_.data() + c.offset);
  if (c.chunk == 0) {
    metrics = c.metrics;
    params_transfer_s = c.params_transfer_s;
    compute_ms = c.compute_ms;
  }
  have_[c.chunk] = true;
  ++received_;
  return true;
}

int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace laof::service
