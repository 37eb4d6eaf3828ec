#include "coordinator/range_owners.h"

#include <algorithm>
#include <stdexcept>

#include "nn/optim/clip.h"
#include "transport/task_ids.h"

namespace laof::service {
namespace {
// A range command of `kind` for worker `w`: range r is owners[r]'s, `tasks` are w's ranges.
AssignMsg owner_command(TaskKind kind, const std::string& w, const std::vector<std::string>& owners,
                        int64_t epoch, const std::string& job_id, int64_t step) {
  AssignMsg a;
  a.worker_id = w;
  a.job_id = job_id;
  a.kind = kind;
  a.step = step;
  a.attempt = epoch;
  a.epoch = epoch;
  a.owners = owners;
  for (size_t r = 0; r < owners.size(); ++r)
    if (owners[r] == w) a.tasks.push_back(static_cast<int64_t>(r));
  return a;
}
}  // namespace

RangeOwners::RangeOwners(int ranges, int64_t param_floats)
    : spans_(nn::flat_ranges(param_floats, ranges)), params_(param_floats) {}

bool RangeOwners::owns(const std::string& worker) const {
  return std::find(owners_.begin(), owners_.end(), worker) != owners_.end();
}

void RangeOwners::clear() {
  if (!owners_.empty()) {
    stale_owners_ = owners_;
    stale_epoch_ = epoch_;
  }
  owners_.clear();
  state_step_ = complete_state_ = -1;
  states_.clear();
  begin_step(-1);
}

std::vector<std::string> RangeOwners::seed(const std::vector<std::string>& workers,
                                           const std::string& job_id, const std::string& spec_text,
                                           int64_t step, const float* params, const float* m,
                                           const float* v, Outbox& out) {
  clear();
  std::vector<std::string> ids = workers;
  std::sort(ids.begin(), ids.end());
  std::vector<std::string> owners;
  for (size_t r = 0; r < spans_.size(); ++r) owners.push_back(ids[r % ids.size()]);
  // The last epoch's owners that own nothing now forget the job's ranges (those that own
  // ranges again drop the old epoch's on own_ranges); a lost one is not reached, and its
  // copies went with its process.
  command(TaskKind::kReleaseRanges, stale_owners_, stale_epoch_, job_id, step, 0.f, out, owners);
  stale_owners_.clear();
  const int64_t epoch = out.next_attempt();
  std::vector<std::string> failed;
  for (const std::string& w : ids) {
    AssignMsg a = owner_command(TaskKind::kOwnRanges, w, owners, epoch, job_id, step);
    if (a.tasks.empty()) continue;
    a.spec_text = spec_text;
    a.param_floats = static_cast<uint64_t>(params_);
    try {
      out.send_assign(w, a);
      for (int64_t r : a.tasks) {
        const nn::FlatRange& s = spans_[static_cast<size_t>(r)];
        const auto n = static_cast<uint64_t>(s.size());
        TensorHeader h{job_id, w, step, epoch, -1, {}, ""};
        h.range = static_cast<int32_t>(r);
        out.send_tensor(w, h, {{params + s.begin, n}, {m + s.begin, n}, {v + s.begin, n}});
        bytes_out_ += 3 * n * sizeof(float);
      }
    } catch (const std::exception&) {
      failed.push_back(w);
    }
  }
  if (!failed.empty()) return failed;
  owners_ = std::move(owners);
  epoch_ = epoch;
  begin_step(step);
  return {};
}

void RangeOwners::begin_step(int64_t step) {
  step_ = step;
  sums_.assign(spans_.size(), 0.0);
  have_.assign(spans_.size(), false);
  have_sums_ = 0;
}

bool RangeOwners::on_report(const ChunkView& c) {
  if (!seeded() || c.attempt != epoch_) return false;  // another epoch: stale
  if (c.range < 0 || c.range >= static_cast<int32_t>(spans_.size()))
    throw std::runtime_error("owner report for range " + std::to_string(c.range) + " of " +
                             std::to_string(spans_.size()));
  const auto r = static_cast<size_t>(c.range);
  if (c.worker_id != owners_[r])
    throw std::runtime_error("report for range " + std::to_string(r) + " from " + c.worker_id +
                             ", its owner is " + owners_[r]);
  if (!c.error.empty())
    throw std::runtime_error("the owner of range " + std::to_string(r) + " reports: " + c.error);
  if (c.task == kRangeSumTask) {
    if (c.step != step_ || have_[r]) return false;  // late or repeated
    if (c.metrics.empty()) throw std::runtime_error("range sum without a value");
    sums_[r] = c.metrics[0];
    have_[r] = true;
    return ++have_sums_ == static_cast<int>(spans_.size());
  }
  if (c.task != kRangeStateTask)
    throw std::runtime_error("owner report with task " + std::to_string(c.task));
  const uint64_t len = 3 * static_cast<uint64_t>(spans_[r].size());
  if (auto e = validate(c, len); !e.empty()) throw std::runtime_error("range state: " + e);
  if (c.step != state_step_) {  // a newer step's states replace an unfinished older one
    if (c.step < state_step_) return false;
    state_step_ = c.step;
    states_.clear();
    for (const nn::FlatRange& s : spans_) states_.emplace_back(3 * static_cast<uint64_t>(s.size()));
  }
  states_[r].add(c);
  for (const TensorAssembly& t : states_)
    if (!t.complete()) return false;
  complete_state_ = state_step_;
  return false;
}

std::vector<std::string> RangeOwners::missing_sums() const {
  std::vector<std::string> v;
  for (size_t r = 0; r < owners_.size(); ++r)
    if (!have_[r] && std::find(v.begin(), v.end(), owners_[r]) == v.end()) v.push_back(owners_[r]);
  std::sort(v.begin(), v.end());
  return v;
}

float RangeOwners::norm() const {
  if (!sums_complete()) throw std::logic_error("RangeOwners::norm before every range's sum");
  return nn::norm_from_sums(sums_);
}

std::vector<std::string> RangeOwners::command(TaskKind kind, const std::vector<std::string>& owners,
                                              int64_t epoch, const std::string& job_id,
                                              int64_t step, float norm, Outbox& out,
                                              const std::vector<std::string>& skip) {
  std::vector<std::string> failed;
  std::vector<std::string> ids = owners;
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  for (const std::string& w : ids) {
    if (std::find(skip.begin(), skip.end(), w) != skip.end()) continue;
    AssignMsg a = owner_command(kind, w, owners, epoch, job_id, step);
    a.grad_norm = norm;
    try {
      out.send_assign(w, a);
    } catch (const std::exception&) {
      failed.push_back(w);
    }
  }
  return failed;
}

std::vector<std::string> RangeOwners::apply(const std::string& job_id, int64_t step, float norm,
                                            Outbox& out) {
  return command(TaskKind::kApplyRanges, owners_, epoch_, job_id, step, norm, out);
}

void RangeOwners::release(const std::string& job_id, Outbox& out) {
  command(TaskKind::kReleaseRanges, owners_, epoch_, job_id, step_, 0.f, out);  // best effort
}

void RangeOwners::take_state(float* params, float* m, float* v) {
  if (complete_state_ < 0) throw std::logic_error("RangeOwners::take_state without a state");
  for (size_t r = 0; r < spans_.size(); ++r) {
    const nn::FlatRange& s = spans_[r];
    const float* x = states_[r].data().data();
    const auto n = static_cast<size_t>(s.size());
    std::copy_n(x, n, params + s.begin);
    std::copy_n(x + n, n, m + s.begin);
    std::copy_n(x + 2 * n, n, v + s.begin);
  }
  complete_state_ = -1;
}

}  // namespace laof::service
