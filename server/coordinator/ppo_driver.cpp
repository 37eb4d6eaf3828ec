#include "coordinator/ppo_driver.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include "transport/job_details.h"
#include "transport/ppo_inputs.h"
#include "transport/rollout_metrics.h"
#include "transport/task_ids.h"

namespace laof::service {
namespace {
double ppo_elapsed_s(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}
}  // namespace

std::string ppo_out_dir(const proto::JobSpec& spec, const std::string& job_dir) {
  const std::string& out = spec.ppo().training().out_dir();
  return out.empty() ? job_dir : out;
}

PpoDriver::PpoDriver(const proto::JobSpec& spec, const std::string& spec_text,
                     const std::string& job_id, const std::string& job_dir, const JournalState& j,
                     Journal& journal)
    : job_id_(job_id),
      spec_text_(spec_text),
      dir_(job_dir),
      out_dir_(ppo_out_dir(spec, job_dir)),
      journal_(journal) {
  // A job started afresh begins its log anew; a resumed one cuts it back to its checkpoint.
  std::error_code ec;
  if (j.checkpoint_step == 0) std::filesystem::remove(out_dir_ + "/metrics.jsonl", ec);
  run_ = std::make_unique<jobs::PpoJobRun>(spec, out_dir_, 1, [id = job_id](const std::string& s) {
    spdlog::info("job {}: {}", id, s);
  });
  if (j.checkpoint_step > 0) {
    run_->resume(dir_ + "/" + j.checkpoint_file);
    if (run_->ppo().iterations_done() != j.checkpoint_step)
      throw std::runtime_error(dir_ + "/" + j.checkpoint_file + ": holds " +
                               std::to_string(run_->ppo().iterations_done()) +
                               " iterations, the journal says " +
                               std::to_string(j.checkpoint_step));
    checkpoint_ = resumed_from_ = j.checkpoint_step;
  }
  const jobs::Ppo& ppo = run_->ppo();
  batch_ = ShardedStep(ppo.model().config().micro_shards, static_cast<int64_t>(ppo.params().size()),
                       0, jobs::PpoModel::kMetrics, kPpoStride);
}

std::string PpoDriver::stage() const {
  switch (kind_) {
    case TaskKind::kPpoRollout:
      return "ppo_rollout";
    case TaskKind::kPpoShard:
      return "ppo_update";
    default:
      return "ppo_eval";
  }
}

std::vector<int64_t> PpoDriver::next_batch() {
  iteration_ended_ = false;
  ++unit_;
  unit_start_ = Clock::now();
  attempts_.clear();
  assembling_.clear();
  tasks_.clear();
  jobs::Ppo& ppo = run_->ppo();
  if (run_->evaluation_due()) {
    kind_ = TaskKind::kPpoEval;
    evals_.clear();
    for (int g = 0; g < run_->eval_groups(); ++g) tasks_.push_back(ppo_task_id(unit_, g));
  } else if (!rolled_out_) {
    kind_ = TaskKind::kPpoRollout;
    rollouts_.clear();
    for (int g = 0; g < ppo.model().groups(); ++g) tasks_.push_back(ppo_task_id(unit_, g));
  } else {
    kind_ = TaskKind::kPpoShard;
    slices_.clear();
    for (const jobs::PpoSlice& s : ppo.slices()) {
      slices_.emplace_back();
      s.append_flat(slices_.back());
    }
    tasks_ = batch_.begin(unit_);
  }
  return tasks_;
}

void PpoDriver::dispatch(const std::string& worker, const std::vector<int64_t>& tasks,
                         Outbox& out) {
  workers_used_.insert(worker);
  const jobs::Ppo& ppo = run_->ppo();
  const std::vector<float>& params = ppo.params();
  const uint64_t np = params.size();
  std::vector<std::pair<const float*, uint64_t>> parts = {{params.data(), np}};
  std::vector<float> inputs;
  uint64_t n_inputs = 0;
  for (int64_t t : tasks) {
    const int k = ppo_task_index(t, unit_);
    if (kind_ == TaskKind::kPpoShard) {
      const std::vector<float>& s = slices_.at(static_cast<size_t>(k));
      parts.push_back({s.data(), s.size()});
      n_inputs += s.size();
    } else if (kind_ == TaskKind::kPpoRollout) {
      append_rollout_input(inputs, k, ppo.iterations_done(), ppo.copies(k));
    }
  }
  if (kind_ == TaskKind::kPpoShard)
    return batch_.send(out, job_id_, worker, kind_, tasks, spec_text_, np, n_inputs, parts);
  if (!inputs.empty()) parts.push_back({inputs.data(), inputs.size()});
  const AssignMsg a =
      assignment(out, job_id_, worker, kind_, unit_, tasks, spec_text_, np, inputs.size());
  attempts_.insert(a.attempt);
  out.send_assign(worker, a);
  send_assigned_tensor(out, a, parts);
}

int64_t PpoDriver::assemble(const ChunkView& c) {
  if (std::find(tasks_.begin(), tasks_.end(), c.task) == tasks_.end())
    throw std::runtime_error("result for task " + std::to_string(c.task) + " that is not in unit " +
                             std::to_string(unit_));
  if (!attempts_.count(c.attempt))
    throw std::runtime_error("result for unknown attempt " + std::to_string(c.attempt));
  if (!c.error.empty()) throw TaskFailed(c.task, c.error);
  const int k = ppo_task_index(c.task, unit_);
  const jobs::Ppo& ppo = run_->ppo();
  if (kind_ == TaskKind::kPpoEval) {
    if (auto e = validate(c, 0); !e.empty()) throw std::runtime_error(e);
    if (evals_.count(k)) return -1;  // a duplicate: the same bits
    const int count = jobs::rollout_group_size(run_->context().setup, k);
    jobs::RolloutGroupResult r =
        rollout_group_from_metrics(c.metrics, count, "evaluation group " + std::to_string(k));
    evals_[k] = std::move(r);
    return c.task;
  }
  // A rollout group's samples: their size says how many episodes ended (at most one per
  // sample).
  const jobs::PpoConfig& cfg = ppo.model().config();
  const int count = ppo.model().group_size(k);
  const int64_t base =
      jobs::PpoGroupSamples::flat_size(count, cfg.horizon, ppo.model().obs_numel(), 0);
  if (c.total_floats < static_cast<uint64_t>(base) ||
      c.total_floats > static_cast<uint64_t>(base + static_cast<int64_t>(count) * cfg.horizon))
    throw std::runtime_error("rollout group " + std::to_string(k) + ": " +
                             std::to_string(c.total_floats) + " floats, expected " +
                             std::to_string(base) + " plus the episodes that ended");
  if (rollouts_.count(k)) return -1;
  const auto key = std::make_pair(c.task, c.attempt);
  auto it = assembling_.find(key);
  if (it != assembling_.end() && it->second.total() != c.total_floats)
    throw std::runtime_error("rollout group " + std::to_string(k) + ": chunks of two sizes");
  if (auto e = validate(c, c.total_floats); !e.empty()) throw std::runtime_error(e);
  if (it == assembling_.end()) it = assembling_.emplace(key, TensorAssembly(c.total_floats)).first;
  it->second.add(c);
  if (!it->second.complete()) return -1;
  const int64_t ended = static_cast<int64_t>(it->second.total()) - base;
  if (it->second.metrics.empty() || it->second.metrics[0] != static_cast<double>(ended))
    throw std::runtime_error("rollout group " + std::to_string(k) + ": metrics[0] does not say " +
                             std::to_string(ended) + " episodes ended");
  // Read now, so that a malformed result is refused before the task counts as done.
  jobs::PpoGroupSamples samples = jobs::PpoGroupSamples::from_flat(
      it->second.data(), k * jobs::kRolloutGroup, count, cfg.horizon, ppo.model().obs_numel(),
      ppo.model().num_actions(), ended);
  assembling_.erase(it);
  rollouts_.emplace(k, std::move(samples));
  return c.task;
}

int64_t PpoDriver::on_chunk(const ChunkView& c) {
  if (c.step != unit_)
    throw std::runtime_error("result for unit " + std::to_string(c.step) + ", current unit is " +
                             std::to_string(unit_));
  if (kind_ == TaskKind::kPpoShard) return batch_.on_chunk(c).task;
  return assemble(c);
}

void PpoDriver::batch_done(Outbox&) {
  jobs::Ppo& ppo = run_->ppo();
  const double took = ppo_elapsed_s(unit_start_);
  if (kind_ == TaskKind::kPpoEval) {
    std::vector<jobs::RolloutGroupResult> groups;
    for (int g = 0; g < run_->eval_groups(); ++g) groups.push_back(evals_.at(g));
    run_->record_evaluation(groups);
    eval_s_ += took;
    return;
  }
  if (kind_ == TaskKind::kPpoRollout) {
    for (int g = 0; g < ppo.model().groups(); ++g) ppo.accept(g, std::move(rollouts_.at(g)));
    rollouts_.clear();
    ppo.begin_update();
    rolled_out_ = true;
    rollout_s_ += took;
    return;
  }
  ppo.apply(batch_.reduce());
  update_s_ += took;
  if (ppo.updates_done() < ppo.updates()) return;
  const jobs::PpoIteration it = ppo.end_iteration();
  run_->record_iteration(it);
  last_loss_ = static_cast<float>(it.loss);
  rolled_out_ = false;
  iteration_ended_ = true;
  // The resume point: written, journalled, then the previous one removed.
  const std::string base = "ppo-" + std::to_string(it.iteration);
  run_->save(dir_ + "/" + base);
  journal_.append("checkpoint " + std::to_string(it.iteration) + " " + base);
  if (checkpoint_ > 0) {
    std::error_code ec;
    const std::string old = dir_ + "/ppo-" + std::to_string(checkpoint_);
    std::filesystem::remove(old + ".safetensors", ec);
    std::filesystem::remove(old + ".state.textproto", ec);
  }
  checkpoint_ = it.iteration;
}

std::string PpoDriver::batch_record() const {
  return iteration_ended_ ? step_record(run_->ppo().iterations_done(), last_loss_) : "";
}

JobResultMsg PpoDriver::finish() {
  const proto::PpoSummary sum = run_->finish();
  JobResultMsg r;
  r.job_id = job_id_;
  r.state = JobState::kDone;
  r.steps = sum.iterations();
  r.final_loss = last_loss_;
  r.params_sha256 = sum.params_sha256();
  r.checkpoint = out_dir_ + "/ppo.safetensors";
  return r;
}

proto::JobDetails PpoDriver::details() const {
  const jobs::Ppo& ppo = run_->ppo();
  proto::JobDetails d;
  d.set_steps(static_cast<int32_t>(ppo.iterations_done()));
  d.set_resumed_from(static_cast<int32_t>(resumed_from_));
  d.set_env_steps(ppo.iterations_done() * ppo.samples_per_iteration());
  d.set_micro_shards(ppo.model().config().micro_shards);
  d.set_param_floats(static_cast<int32_t>(ppo.params().size()));
  d.set_rollout_groups(ppo.model().groups());
  d.set_rollout_seconds(rounded(rollout_s_, 3));
  d.set_update_seconds(rounded(update_s_, 3));
  d.set_eval_seconds(rounded(eval_s_, 3));
  d.set_wall_seconds(rounded(ppo_elapsed_s(started_), 3));
  d.set_out_dir(out_dir_);
  add_ids(d.mutable_workers(), workers_used_);
  return d;
}

}  // namespace laof::service
