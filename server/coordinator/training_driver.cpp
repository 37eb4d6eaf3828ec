#include "coordinator/training_driver.h"

#include <spdlog/spdlog.h>

#include <algorithm>

#include "io/sha256.h"
#include "nn/checkpoint.h"
#include "transport/job_details.h"

namespace laof::service {
namespace {
using Clock = std::chrono::steady_clock;
double seconds(Clock::duration d) {
  return std::chrono::duration<double>(d).count();
}
}  // namespace

TrainingDriver::TrainingDriver(const proto::JobSpec& spec, const std::string& spec_text,
                               const std::string& job_id, const std::string& job_dir,
                               const JournalState& j, Journal& journal)
    : job_id_(job_id), dir_(job_dir), spec_text_(spec_text), journal_(journal) {
  run_ = std::make_unique<jobs::TrainingRun>(jobs::training_setup(spec));
  log_ = std::make_unique<io::RunLog>(dir_);
  const nn::ParamStore& store = run_->model.store();
  n_shards_ = run_->setup.train.micro_shards;
  n_params_ = store.params.total();
  n_buffers_ = store.buffers.total();
  n_stats_ = store.stats.total();
  local_ = run_->trainer.local_sgd();
  ranged_ = run_->setup.train.reduce_ranges > 1;
  if (ranged_) owners_ = RangeOwners(run_->setup.train.reduce_ranges, n_params_);
  // With ranges the coordinator gets no gradients: results are statistics only.
  batch_ = local_
               ? ShardedStep(n_shards_, run_->trainer.state_floats(), 0, methods::kNumRoundMetrics)
               : ShardedStep(n_shards_, ranged_ ? 0 : n_params_, n_stats_, methods::kNumMetrics);
  if (j.checkpoint_step > 0) {
    checkpoint_step_ = j.checkpoint_step;
    checkpoint_file_ = j.checkpoint_file;
    restore_checkpoint();
    resumed_from_ = checkpoint_step_;
  }
}

void TrainingDriver::restore_checkpoint() {
  const std::string path = dir_ + "/" + checkpoint_file_;
  nn::TrainingState st = nn::load_checkpoint(path, run_->model.store());
  if (!st.has_optimizer || st.step != checkpoint_step_)
    throw std::runtime_error(path + ": checkpoint does not hold step " +
                             std::to_string(checkpoint_step_) + " with optimizer state");
  methods::Trainer& t = run_->trainer;
  t.params() = std::move(st.params);
  t.buffers() = std::move(st.buffers);
  t.optimizer() = std::move(st.optimizer);
  t.set_steps_done(st.step);
}

std::vector<int64_t> TrainingDriver::next_batch() {
  if (roll_back_) roll_back();
  // The last step is applied; its state is on the way from the owners.
  if (ranged_ && progress() >= total()) return {};
  step_ = run_->trainer.steps_done();
  step_start_ = Clock::now();
  if (ranged_) owners_.begin_step(step_);
  if (!local_) return batch_.begin(step_);
  state_ = run_->trainer.state();  // what every replica of the round starts from
  return batch_.begin(run_->trainer.round_of(step_));
}

void TrainingDriver::dispatch(const std::string& worker, const std::vector<int64_t>& tasks,
                              Outbox& out) {
  const auto t0 = Clock::now();
  const auto np = static_cast<uint64_t>(n_params_), nb = static_cast<uint64_t>(n_buffers_);
  // The tensor bytes the coordinator writes (issue 14: its traffic per step).
  bytes_out_ += 4 * (ranged_ ? nb : local_ ? state_.size() : np + nb);
  if (ranged_) {  // the buffers; the parameters come from the ranges' owners
    if (!owners_.seeded()) throw std::logic_error("a sharded-reduction dispatch before prepare");
    batch_.send(out, job_id_, worker, task_kind(), tasks, spec_text_, np, nb,
                {{run_->trainer.buffers().data(), nb}}, owners_.epoch(), &owners_.owners());
  } else if (local_) {  // the round's state: every replica starts from it
    batch_.send(out, job_id_, worker, task_kind(), tasks, spec_text_, np, nb,
                {{state_.data(), state_.size()}});
  } else {
    batch_.send(out, job_id_, worker, task_kind(), tasks, spec_text_, np, nb,
                {{run_->trainer.params().data(), np}, {run_->trainer.buffers().data(), nb}});
  }
  if (step_ > resumed_from_) send_s_ += seconds(Clock::now() - t0);
  workers_used_.insert(worker);
}

int64_t TrainingDriver::on_chunk(const ChunkView& c) {
  bytes_in_ += c.n * sizeof(float);  // every result chunk read, duplicates too
  if (ranged_ && c.range >= 0) {     // a range owner's report: a sum of squares, or its state
    const bool sums = owners_.on_report(c);
    if (owners_.state_step() >= 0) take_owner_state();
    return sums ? kBatchPart : -1;
  }
  const ShardedStep::Complete done = batch_.on_chunk(c);
  if (done.task >= 0 && done.compute_ms > 0) {
    compute_ms_ += done.compute_ms;
    ++computed_;
  }
  if (done.task >= 0 && step_ > resumed_from_ && done.transfer_s > 0) {
    const double bytes =
        static_cast<double>(local_ ? state_.size() * 4 : (n_params_ + n_buffers_) * 4);
    sync_s_ += done.transfer_s;
    sync_bytes_ += bytes;
    ++sync_samples_;
    if (sync_rates_.size() < 100000) sync_rates_.push_back(bytes / done.transfer_s / 1e6);
  }
  return done.task;
}

void TrainingDriver::batch_done(Outbox& out) {
  const auto t0 = Clock::now();
  nn::ShardBuffers& sum = batch_.reduce();
  methods::StepMetrics m;
  if (ranged_) {
    const float norm = owners_.norm();
    m = run_->trainer.apply_elsewhere(sum, norm);
    owners_.begin_step(batch_.step() + 1);  // this step's sums are used up
    const std::vector<std::string> failed = owners_.apply(job_id_, batch_.step(), norm, out);
    if (!failed.empty()) {  // that owner cannot go on: the job rolls back
      spdlog::warn("job {}: apply_ranges could not be sent to {}; rolling back", job_id_,
                   failed.front());
      roll_back_ = true;
    }
  } else {
    m = local_ ? run_->trainer.apply_round(batch_.step(), sum) : run_->trainer.apply(sum);
  }
  const auto t1 = Clock::now();
  last_loss_ = m.loss;
  const int64_t done = run_->trainer.steps_done();
  // The scalars `laof train` logs, named like the authors' (a step replayed after a restart
  // appears twice; readers keep the last).
  log_->log(done, methods::log_scalars(m));
  const int64_t every = run_->setup.checkpoint_every;
  // (With ranges the checkpoint waits for the owners' states: take_owner_state.)
  if (!ranged_ && every > 0 && done % every == 0 && done < total()) write_checkpoint(done);
  const auto t2 = Clock::now();
  if (step_ > resumed_from_) {
    step_s_ += seconds(t1 - step_start_);
    aggregate_s_ += seconds(t1 - t0);
    checkpoint_s_ += seconds(t2 - t1);
    ++timed_steps_;
  }
}

void TrainingDriver::write_checkpoint(int64_t done) {
  const std::string file = "ckpt-" + std::to_string(done) + ".safetensors";
  nn::save_checkpoint(dir_ + "/" + file, run_->model.store(), training_state());
  journal_.append("checkpoint " + std::to_string(done) + " " + file);
  checkpoint_step_ = done;
  checkpoint_file_ = file;
}

// The owners send their state after applying a checkpoint step or the last one, on the writer
// they send the next step's sums on: it is complete before that step can be, so the buffers
// are still those of the same step.
void TrainingDriver::take_owner_state() {
  const int64_t v = owners_.state_step();
  methods::Trainer& t = run_->trainer;
  owners_.take_state(t.params().data(), t.optimizer().m().data(), t.optimizer().v().data());
  if (v != t.steps_done()) {  // cannot happen with ordered writers; never checkpoint it
    spdlog::warn("job {}: the owners' state of step {} came at step {}: rolling back", job_id_, v,
                 t.steps_done());
    roll_back_ = true;
    return;
  }
  t.optimizer().set_steps(v);
  if (v >= total())
    final_in_ = true;
  else if (run_->setup.checkpoint_every > 0 && v % run_->setup.checkpoint_every == 0)
    write_checkpoint(v);
}

std::vector<std::string> TrainingDriver::prepare(const std::vector<std::string>& workers,
                                                 Outbox& out) {
  if (!ranged_ || owners_.seeded() || workers.empty()) return {};
  if (roll_back_) roll_back();
  const methods::Trainer& t = run_->trainer;
  const uint64_t before = owners_.bytes_out();
  const std::vector<std::string> failed =
      owners_.seed(workers, job_id_, spec_text_, t.steps_done(), t.params().data(),
                   t.optimizer().m().data(), t.optimizer().v().data(), out);
  bytes_out_ += owners_.bytes_out() - before;
  if (failed.empty()) last_owners_ = owners_.owners();
  return failed;
}

bool TrainingDriver::worker_lost(const std::string& worker) {
  if (!ranged_ || !owners_.owns(worker)) return false;
  spdlog::warn("job {}: range owner {} lost at step {}: rolling back to step {}", job_id_, worker,
               run_->trainer.steps_done(), checkpoint_step_);
  roll_back_ = true;
  owners_.clear();
  return true;
}

void TrainingDriver::roll_back() {
  roll_back_ = false;
  owners_.clear();
  final_in_ = false;
  ++rollbacks_;
  methods::Trainer& t = run_->trainer;
  const nn::ParamStore& store = run_->model.store();
  if (checkpoint_step_ > 0) {
    restore_checkpoint();
  } else {
    t.params() = store.init_params(t.config().seed);
    t.buffers() = store.init_buffers(t.config().seed);
    t.optimizer() = nn::AdamW(store.params.total(), t.config().adamw);
    t.set_steps_done(0);
  }
  journal_.append("rollback " + std::to_string(t.steps_done()));
}

void TrainingDriver::end(Outbox& out) {
  if (ranged_ && owners_.seeded()) owners_.release(job_id_, out);
}

std::string TrainingDriver::batch_record() const {
  return step_record(run_->trainer.steps_done(), last_loss_);
}

proto::JobDetails TrainingDriver::details() const {
  const double n = timed_steps_ > 0 ? static_cast<double>(timed_steps_) : 1.0;
  // The median transfer: one descheduled worker (a busy host) does not set the figure.
  std::vector<double> rates = sync_rates_;
  std::sort(rates.begin(), rates.end());
  const double median = rates.empty() ? 0.0 : rates[rates.size() / 2];
  proto::JobDetails d;
  d.set_steps(static_cast<int32_t>(total()));
  d.set_resumed_from(static_cast<int32_t>(resumed_from_));
  d.set_micro_shards(n_shards_);
  d.set_batch_size(run_->setup.train.batch_size);
  d.set_param_floats(static_cast<int32_t>(n_params_));
  d.set_buffer_floats(static_cast<int32_t>(n_buffers_));
  d.set_timed_steps(static_cast<int32_t>(timed_steps_));
  d.set_step_ms(rounded(1e3 * step_s_ / n, 3));
  d.set_aggregate_ms(rounded(1e3 * aggregate_s_ / n, 3));
  d.set_aggregate_share(rounded(step_s_ > 0 ? aggregate_s_ / step_s_ : 0.0, 4));
  d.set_param_send_ms(rounded(1e3 * send_s_ / n, 3));
  d.set_checkpoint_ms(rounded(1e3 * checkpoint_s_ / n, 3));
  d.set_param_sync_mb_s(rounded(sync_s_ > 0 ? sync_bytes_ / sync_s_ / 1e6 : 0.0, 1));
  d.set_param_sync_median_mb_s(rounded(median, 1));
  d.set_param_syncs(static_cast<int32_t>(sync_samples_));
  d.set_stats_floats(static_cast<int32_t>(n_stats_));
  d.set_coordinator_bytes_in(static_cast<double>(bytes_in_));
  d.set_coordinator_bytes_out(static_cast<double>(bytes_out_));
  d.set_shard_compute_ms(
      rounded(computed_ > 0 ? compute_ms_ / static_cast<double>(computed_) : 0.0, 3));
  add_ids(d.mutable_workers(), workers_used_);
  if (ranged_) {
    d.set_reduce_ranges(run_->setup.train.reduce_ranges);
    for (const std::string& o : last_owners_) d.add_range_owners(o);
    d.set_rollbacks(static_cast<int32_t>(rollbacks_));
  }
  return d;
}

nn::TrainingState TrainingDriver::training_state() const {
  nn::TrainingState st;
  st.model = job_id_;
  st.params = run_->trainer.params();
  st.buffers = run_->trainer.buffers();
  st.has_optimizer = true;
  st.optimizer = run_->trainer.optimizer();
  st.step = run_->trainer.steps_done();
  return st;
}

JobResultMsg TrainingDriver::finish() {
  const nn::TrainingState st = training_state();
  const std::string file = "final.safetensors";
  nn::save_checkpoint(dir_ + "/" + file, run_->model.store(), st);
  JobResultMsg r;
  r.job_id = job_id_;
  r.state = JobState::kDone;
  r.steps = st.step;
  r.final_loss = last_loss_;
  r.params_sha256 = io::sha256_floats(run_->trainer.params());
  r.checkpoint = dir_ + "/" + file;
  return r;
}

}  // namespace laof::service
