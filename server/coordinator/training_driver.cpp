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
  batch_ = local_
               ? ShardedStep(n_shards_, run_->trainer.state_floats(), 0, methods::kNumRoundMetrics)
               : ShardedStep(n_shards_, n_params_, n_stats_, methods::kNumMetrics);
  if (j.checkpoint_step > 0) {
    const std::string path = dir_ + "/" + j.checkpoint_file;
    nn::TrainingState st = nn::load_checkpoint(path, store);
    if (!st.has_optimizer || st.step != j.checkpoint_step)
      throw std::runtime_error(path + ": checkpoint does not hold step " +
                               std::to_string(j.checkpoint_step) + " with optimizer state");
    run_->trainer.params() = std::move(st.params);
    run_->trainer.buffers() = std::move(st.buffers);
    run_->trainer.optimizer() = std::move(st.optimizer);
    run_->trainer.set_steps_done(st.step);
    resumed_from_ = st.step;
  }
}

std::vector<int64_t> TrainingDriver::next_batch() {
  step_ = run_->trainer.steps_done();
  step_start_ = Clock::now();
  if (!local_) return batch_.begin(step_);
  state_ = run_->trainer.state();  // what every replica of the round starts from
  return batch_.begin(run_->trainer.round_of(step_));
}

void TrainingDriver::dispatch(const std::string& worker, const std::vector<int64_t>& tasks,
                              Outbox& out) {
  const auto t0 = Clock::now();
  const auto np = static_cast<uint64_t>(n_params_), nb = static_cast<uint64_t>(n_buffers_);
  // The tensor bytes the coordinator writes (issue 14: its traffic per step).
  bytes_out_ += 4 * (local_ ? state_.size() : np + nb);
  if (local_)  // the round's state: every replica starts from it
    batch_.send(out, job_id_, worker, task_kind(), tasks, spec_text_, np, nb,
                {{state_.data(), state_.size()}});
  else
    batch_.send(out, job_id_, worker, task_kind(), tasks, spec_text_, np, nb,
                {{run_->trainer.params().data(), np}, {run_->trainer.buffers().data(), nb}});
  if (step_ > resumed_from_) send_s_ += seconds(Clock::now() - t0);
  workers_used_.insert(worker);
}

int64_t TrainingDriver::on_chunk(const ChunkView& c) {
  bytes_in_ += c.n * sizeof(float);  // every result chunk read, duplicates too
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

void TrainingDriver::batch_done() {
  const auto t0 = Clock::now();
  nn::ShardBuffers& sum = batch_.reduce();
  const methods::StepMetrics m =
      local_ ? run_->trainer.apply_round(batch_.step(), sum) : run_->trainer.apply(sum);
  const auto t1 = Clock::now();
  last_loss_ = m.loss;
  const int64_t done = run_->trainer.steps_done();
  // The scalars `laof train` logs, named like the authors' (a step replayed after a restart
  // appears twice; readers keep the last).
  log_->log(done, methods::log_scalars(m));
  const int64_t every = run_->setup.checkpoint_every;
  if (every > 0 && done % every == 0 && done < total()) {
    const std::string file = "ckpt-" + std::to_string(done) + ".safetensors";
    nn::save_checkpoint(dir_ + "/" + file, run_->model.store(), training_state());
    journal_.append("checkpoint " + std::to_string(done) + " " + file);
  }
  const auto t2 = Clock::now();
  if (step_ > resumed_from_) {
    step_s_ += seconds(t1 - step_start_);
    aggregate_s_ += seconds(t1 - t0);
    checkpoint_s_ += seconds(t2 - t1);
    ++timed_steps_;
  }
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
