#include "coordinator/sharded_step.h"

#include <cstdio>
#include <stdexcept>
#include <string>

#include "transport/task_ids.h"

namespace laof::service {

std::string step_record(int64_t steps_done, float loss) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", static_cast<double>(loss));
  return "step " + std::to_string(steps_done) + " " + buf;
}

ShardedStep::ShardedStep(int n_shards, int64_t n_grads, int64_t n_stats, size_t n_metrics,
                         int64_t stride)
    : n_(n_shards),
      stride_(stride > 0 ? stride : n_shards),
      n_grads_(n_grads),
      n_stats_(n_stats),
      n_metrics_(n_metrics),
      reducer_(n_shards, n_grads, n_stats, n_metrics) {}

std::vector<int64_t> ShardedStep::begin(int64_t step) {
  step_ = step;
  reducer_.reset();
  assembling_.clear();
  attempts_.clear();
  std::vector<int64_t> tasks;
  check_shards(n_);
  for (int s = 0; s < n_; ++s) tasks.push_back(step * stride_ + s);
  return tasks;
}

AssignMsg assignment(Outbox& out, const std::string& job_id, const std::string& worker,
                     TaskKind kind, int64_t step, const std::vector<int64_t>& tasks,
                     const std::string& spec_text, uint64_t param_floats, uint64_t buffer_floats) {
  AssignMsg a;
  a.worker_id = worker;
  a.job_id = job_id;
  a.kind = kind;
  a.step = step;
  a.attempt = out.next_attempt();
  a.tasks = tasks;
  a.spec_text = spec_text;
  a.param_floats = param_floats;
  a.buffer_floats = buffer_floats;
  return a;
}

void send_assigned_tensor(Outbox& out, const AssignMsg& a,
                          const std::vector<std::pair<const float*, uint64_t>>& parts) {
  TensorHeader h;
  h.job_id = a.job_id;
  h.worker_id = a.worker_id;
  h.step = a.step;
  h.attempt = a.attempt;
  h.task = -1;
  out.send_tensor(a.worker_id, h, parts);
}

void ShardedStep::send(Outbox& out, const std::string& job_id, const std::string& worker,
                       TaskKind kind, const std::vector<int64_t>& tasks,
                       const std::string& spec_text, uint64_t param_floats, uint64_t buffer_floats,
                       const std::vector<std::pair<const float*, uint64_t>>& parts, int64_t epoch,
                       const std::vector<std::string>* owners) {
  AssignMsg a =
      assignment(out, job_id, worker, kind, step_, tasks, spec_text, param_floats, buffer_floats);
  if (owners != nullptr) {
    a.epoch = epoch;
    a.owners = *owners;
  }
  attempts_.insert(a.attempt);
  out.send_assign(worker, a);
  uint64_t total = 0;
  for (const auto& p : parts) total += p.second;
  if (owners != nullptr && total == 0) return;
  send_assigned_tensor(out, a, parts);
}

ShardedStep::Complete ShardedStep::on_chunk(const ChunkView& c) {
  if (c.step != step_)
    throw std::runtime_error("result for step " + std::to_string(c.step) + ", current step is " +
                             std::to_string(step_));
  const int64_t lo = step_ * stride_, hi = lo + n_;
  if (c.task < lo || c.task >= hi)
    throw std::runtime_error("result for task " + std::to_string(c.task) +
                             " outside this step's tasks [" + std::to_string(lo) + ", " +
                             std::to_string(hi) + ")");
  if (!attempts_.count(c.attempt))
    throw std::runtime_error("result for unknown attempt " + std::to_string(c.attempt));
  if (!c.error.empty()) throw TaskFailed(c.task, c.error);
  const uint64_t expected = static_cast<uint64_t>(n_grads_ + n_stats_);
  if (auto e = validate(c, expected); !e.empty()) throw std::runtime_error(e);
  if (c.chunk == 0 && c.metrics.size() < n_metrics_)
    throw std::runtime_error("result chunk 0 has " + std::to_string(c.metrics.size()) +
                             " metrics, expected at least " + std::to_string(n_metrics_));
  const auto key = std::make_pair(c.task, c.attempt);
  auto it = assembling_.find(key);
  if (it == assembling_.end()) it = assembling_.emplace(key, TensorAssembly(expected)).first;
  it->second.add(c);
  if (!it->second.complete()) return {};
  TensorAssembly done = std::move(it->second);
  assembling_.erase(it);
  // (put() takes the first n_metrics; a duplicate shard changes nothing.)
  if (!reducer_.put(static_cast<int>(c.task - lo), done.data(), done.metrics)) return {};
  Complete r;
  r.task = c.task;
  // Durations on the worker's clock (never a difference of two hosts' clocks); anything
  // negative, not finite or above an hour is not one and counts as unknown.
  if (done.params_transfer_s > 0 && done.params_transfer_s < 3600)
    r.transfer_s = done.params_transfer_s;
  if (done.compute_ms > 0 && done.compute_ms < 3.6e6) r.compute_ms = done.compute_ms;
  return r;
}

}  // namespace laof::service
