#include "range_owner.h"

#include <stdexcept>

#include "jobs/job_spec.h"
#include "nn/optim/clip.h"
#include "transport/task_ids.h"

namespace laof::service {
namespace {
std::string where(const std::string& job, int64_t range) {
  return "job " + job + ", range " + std::to_string(range);
}
}  // namespace

RangeOwner::RangeOwner(std::string self, Send to_coordinator, Send publish, Unpublish unpublish)
    : self_(std::move(self)),
      to_coordinator_(std::move(to_coordinator)),
      publish_(std::move(publish)),
      unpublish_(std::move(unpublish)) {}

std::map<std::pair<std::string, int>, RangeOwner::Range>::iterator RangeOwner::drop(
    std::map<std::pair<std::string, int>, Range>::iterator it) {
  const Range& r = it->second;
  if (r.active) unpublish_(r.job, r.index, r.epoch, static_cast<uint64_t>(r.span.size()));
  return ranges_.erase(it);
}

RangeOwner::Range* RangeOwner::find(const std::string& job, int64_t range, int64_t epoch) {
  if (range < 0 || range >= static_cast<int64_t>(kMaxRanges)) return nullptr;
  auto it = ranges_.find({job, static_cast<int>(range)});
  if (it == ranges_.end() || it->second.epoch != epoch) return nullptr;
  return &it->second;
}

void RangeOwner::on_command(const AssignMsg& a) {
  const auto n_ranges = static_cast<int>(a.owners.size());
  switch (a.kind) {
    case TaskKind::kOwnRanges: {
      const jobs::TrainingSetup s = jobs::training_setup(jobs::parse_spec(a.spec_text));
      if (s.train.reduce_ranges != n_ranges)
        throw std::runtime_error("own_ranges of job " + a.job_id + ": " + std::to_string(n_ranges) +
                                 " owners for reduce_ranges " +
                                 std::to_string(s.train.reduce_ranges));
      const std::vector<nn::FlatRange> spans =
          nn::flat_ranges(static_cast<int64_t>(a.param_floats), n_ranges);
      // A new epoch replaces whatever this worker held of the job.
      for (auto it = ranges_.begin(); it != ranges_.end();)
        it = it->first.first == a.job_id && it->second.epoch != a.epoch ? drop(it) : std::next(it);
      for (int64_t t : a.tasks) {
        const int idx = static_cast<int>(t);
        if (ranges_.count({a.job_id, idx})) continue;  // a repeated command
        Range& r = ranges_[{a.job_id, idx}];
        r.job = a.job_id;
        r.index = idx;
        r.epoch = a.epoch;
        r.span = spans[static_cast<size_t>(idx)];
        r.n_shards = s.train.micro_shards;
        r.clip_norm = s.train.clip_norm;
        r.schedule = s.train.schedule;
        r.checkpoint_every = s.checkpoint_every;
        r.total_steps = s.steps;
        r.adamw = s.train.adamw;
        r.step = a.step;
        r.incoming = std::make_unique<TensorAssembly>(3 * static_cast<uint64_t>(r.span.size()));
        r.reducer = ShardReducer(r.n_shards, r.span.size(), 0, 0);
        auto e = early_.find({a.job_id, idx, a.epoch});
        if (e != early_.end()) {
          if (e->second.first == r.step && e->second.second.total() == r.incoming->total())
            *r.incoming = std::move(e->second.second);
          early_.erase(e);
        }
        activate_if_complete(r);
      }
      return;
    }
    case TaskKind::kApplyRanges:
      for (int64_t t : a.tasks) {
        Range* r = find(a.job_id, t, a.epoch);
        if (r == nullptr)
          throw std::runtime_error(where(a.job_id, t) + ": not owned in this epoch");
        if (r->active && r->step == a.step + 1) continue;  // applied already (a repeat)
        if (!r->active || r->step != a.step || !r->reducer.complete())
          throw std::runtime_error(where(a.job_id, t) + ": apply step " + std::to_string(a.step) +
                                   " but the range holds step " + std::to_string(r->step) +
                                   (r->reducer.complete() ? "" : " with shards missing"));
        nn::ShardBuffers& sum = r->reducer.reduce();
        r->opt.step(sum.grads.data(), static_cast<float>(a.grad_norm), r->clip_norm,
                    r->schedule.lr(r->step));
        ++r->step;
        r->reducer.reset();
        r->slices.clear();
        // The state first: on the same writer as the next step's sums, so the coordinator has
        // it before it can finish that step. After the last step nobody needs the range.
        if (r->step >= r->total_steps) {
          send_state(*r);
          drop(ranges_.find({r->job, r->index}));
          continue;
        }
        if (r->checkpoint_every > 0 && r->step % r->checkpoint_every == 0) send_state(*r);
        publish(*r);
      }
      return;
    case TaskKind::kReleaseRanges:
      for (auto it = ranges_.begin(); it != ranges_.end();)
        it = it->first.first == a.job_id ? drop(it) : std::next(it);
      return;
    default:
      throw std::runtime_error("not a range command: " + to_string(a.kind));
  }
}

void RangeOwner::on_state(const ChunkView& c) {
  Range* r = find(c.job_id, c.range, c.attempt);
  if (r == nullptr) {  // before its own_ranges (or of an epoch that is over: it ages out)
    if (c.range < 0 || c.range >= static_cast<int64_t>(kMaxRanges) ||
        c.total_floats > kMaxTensorFloats || !validate(c, c.total_floats).empty())
      return;
    const auto key = std::make_tuple(c.job_id, static_cast<int>(c.range), c.attempt);
    auto it = early_.find(key);
    if (it == early_.end()) {
      if (early_.size() >= kEarly) early_.erase(early_.begin());
      it = early_.emplace(key, std::make_pair(c.step, TensorAssembly(c.total_floats))).first;
    }
    if (it->second.first == c.step && it->second.second.total() == c.total_floats)
      it->second.second.add(c);
    return;
  }
  if (r->active || !r->incoming) return;  // a repeat
  if (c.step != r->step)
    throw std::runtime_error(where(c.job_id, c.range) + ": state of step " +
                             std::to_string(c.step) + ", own_ranges said " +
                             std::to_string(r->step));
  if (auto e = validate(c, r->incoming->total()); !e.empty())
    throw std::runtime_error(where(c.job_id, c.range) + " state: " + e);
  r->incoming->add(c);
  activate_if_complete(*r);
}

void RangeOwner::activate_if_complete(Range& r) {
  if (r.active || !r.incoming || !r.incoming->complete()) return;
  const float* x = r.incoming->data().data();
  const int64_t n = r.span.size();
  r.opt = nn::RangeOptimizer(r.span, r.adamw, x, x + n, x + 2 * n, r.step);
  r.incoming.reset();
  r.active = true;
  publish(r);
}

void RangeOwner::on_slice(const ChunkView& c) {
  Range* r = find(c.job_id, c.range, c.attempt);
  if (r == nullptr || !r->active) return;  // another epoch (rolled back), or released
  if (c.step != r->step) return;           // a late copy of a step already applied
  const int64_t lo = first_task_of_step(c.step, r->n_shards);
  if (c.task < lo || c.task >= lo + r->n_shards)
    throw std::runtime_error(where(c.job_id, c.range) + ": slice of task " +
                             std::to_string(c.task) + ", not of step " + std::to_string(c.step));
  if (auto e = validate(c, static_cast<uint64_t>(r->span.size())); !e.empty())
    throw std::runtime_error(where(c.job_id, c.range) + " slice from " + c.worker_id + ": " + e);
  const int shard = shard_task(c.task, r->n_shards).shard;
  if (r->reducer.folded() > shard) return;  // in already
  auto key = std::make_pair(c.task, c.worker_id);
  auto it = r->slices.find(key);
  if (it == r->slices.end())
    it = r->slices.emplace(key, TensorAssembly(static_cast<uint64_t>(r->span.size()))).first;
  it->second.add(c);
  if (!it->second.complete()) return;
  TensorAssembly done = std::move(it->second);
  r->slices.erase(it);
  // A duplicate shard changes nothing; the put that completes the shards sends the sum (once:
  // every slice of a complete step returns above).
  if (!r->reducer.put(shard, done.data(), {}) || !r->reducer.complete()) return;
  const nn::ShardBuffers& sum = r->reducer.reduce();
  TensorHeader h{r->job, self_, r->step, r->epoch, kRangeSumTask, {}, ""};
  h.metrics = {nn::sum_squares(sum.grads.data(), r->span.size())};
  h.range = r->index;
  to_coordinator_(h, {});
}

void RangeOwner::publish(Range& r) {
  TensorHeader h{r.job, self_, r.step, r.epoch, -1, {}, ""};
  h.range = r.index;
  publish_(h, {{r.opt.params().data(), r.opt.params().size()}});
}

void RangeOwner::send_state(Range& r) {
  TensorHeader h{r.job, self_, r.step, r.epoch, kRangeStateTask, {}, ""};
  h.range = r.index;
  const auto n = static_cast<uint64_t>(r.span.size());
  to_coordinator_(
      h, {{r.opt.params().data(), n}, {r.opt.adam().m().data(), n}, {r.opt.adam().v().data(), n}});
}

}  // namespace laof::service
