#include "coordinator/evaluation_driver.h"

#include <google/protobuf/text_format.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include "io/atomic_file.h"
#include "io/files.h"
#include "io/json.h"
#include "io/sha256.h"
#include "jobs/run.h"
#include "laof/run.pb.h"
#include "nn/checkpoint.h"
#include "transport/job_details.h"
#include "transport/rollout_metrics.h"

namespace laof::service {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double seconds(Clock::duration d) {
  return std::chrono::duration<double>(d).count();
}

// distill/loss of each step in a metrics.jsonl written by RunLog (the last line of a step wins:
// a step replayed after a restart appears twice). Values were printed with %.9g from floats,
// so they read back exactly. A last line cut short (a killed run) is skipped; any other line
// that is not JSON throws, naming the file and line.
std::map<int64_t, float> logged_losses(const std::string& path) {
  std::map<int64_t, float> out;
  std::ifstream f(path);
  int line_no = 0;
  for (std::string line; std::getline(f, line);) {
    ++line_no;
    if (line.empty()) continue;
    const std::string where = path + ":" + std::to_string(line_no);
    io::Json rec;
    try {
      rec = io::parse_json(line, where);
    } catch (const std::exception&) {
      if (f.peek() == std::char_traits<char>::eof()) break;  // the cut-short last line
      throw;
    }
    const io::Json* step = io::find_member(rec, "step");
    const io::Json* loss = io::find_member(rec, "distill/loss");
    if (step == nullptr || loss == nullptr || loss->is_null()) continue;
    out[io::get_i64(*step, where + ": step")] =
        static_cast<float>(io::get_double(*loss, where + ": distill/loss"));
  }
  return out;
}

// The stage-3 phases: the evaluate task, then (when stage 3 will roll out: a distilled policy
// and labelled windows) one rollout task per decoder input and group.
std::vector<PhasedDriver::Phase> stage3_phases(const proto::JobSpec& spec) {
  std::vector<PhasedDriver::Phase> phases = {{TaskKind::kEvaluate, "stage3", {0}, {}}};
  const proto::JobSpec t = jobs::evaluation_training_spec(spec);
  const jobs::TrainingSetup s = jobs::training_setup(t);
  if (s.distill.steps == 0 || s.data.synthetic || s.action_ratio <= 0) return phases;
  PhasedDriver::Phase r{TaskKind::kEvaluateRollout, "rollouts", {}, {}};
  for (int input : jobs::stage3_inputs(s))
    for (int g = 0; g < jobs::rollout_groups(s); ++g)
      r.tasks.push_back(static_cast<int64_t>(input) * kRolloutStride + g);
  phases.push_back(r);
  return phases;
}

// The journal without rollout tasks: their results live only in memory.
JournalState without_rollouts(JournalState j) {
  for (auto it = j.tasks_done.begin(); it != j.tasks_done.end();)
    it = it->first == TaskKind::kEvaluateRollout ? j.tasks_done.erase(it) : std::next(it);
  return j;
}

}  // namespace

EvaluationDriver::EvaluationDriver(const proto::JobSpec& spec, const std::string& spec_text,
                                   const std::string& job_id, const std::string& job_dir,
                                   const JournalState& j, Journal& journal)
    : spec_(spec),
      job_id_(job_id),
      dir_(job_dir),
      spec_text_(spec_text),
      journal_(journal),
      evaluate_(job_id, spec_text, stage3_phases(spec), without_rollouts(j)) {
  const proto::JobSpec t = jobs::evaluation_training_spec(spec);  // throws on an invalid spec
  const std::string& ckpt = spec.evaluation().checkpoint();       // empty for bc (no stage 1)
  if (!ckpt.empty() && !fs::exists(ckpt))
    throw std::invalid_argument("evaluation.checkpoint " + ckpt + " does not exist");
  run_ = std::make_unique<jobs::TrainingRun>(jobs::training_setup(t), 1);
  if (!ckpt.empty()) run_->load_parameters(ckpt);
  const jobs::TrainingSetup& s = run_->setup;
  steps_ = s.distill.steps;
  loss_tail_ = jobs::TailMean(steps_);
  n_shards_ = s.train.micro_shards;
  batch_size_ = s.distill.batch_size;
  dist_ = std::make_unique<jobs::Distiller>(run_->model, run_->trainer.params(),
                                            run_->trainer.buffers(), *run_->data, s, 1);
  batch_ = ShardedStep(n_shards_, static_cast<int64_t>(dist_->params().size()), 0,
                       jobs::Distiller::kMetrics);
  log_ = std::make_unique<io::RunLog>(dir_);
  // The stage-2 test curve, as `laof train` logs it (jobs::Distiller::curve_point).
  // Not for bc, which has no latent to score against.
  score_test_ =
      !dist_->behaviour_cloning() && run_->data && run_->data->windows(jobs::Pool::kTest) > 0;
  if (score_test_)
    dist_->prepare_test(jobs::Pool::kTest, jobs::Distiller::kTestCurveStream,
                        jobs::Distiller::kTestCurveWindows);
  if (j.policy_checkpoint_step > 0) {
    const std::string path = dir_ + "/" + j.policy_checkpoint_file;
    nn::TrainingState p = nn::load_checkpoint(path, dist_->policy().store);
    if (!p.has_optimizer || p.step != j.policy_checkpoint_step || p.step > steps_)
      throw std::runtime_error(path + ": checkpoint does not hold distillation step " +
                               std::to_string(j.policy_checkpoint_step) + " with optimizer state");
    dist_->params() = std::move(p.params);
    dist_->optimizer() = std::move(p.optimizer);
    dist_->set_steps_done(p.step);
    resumed_from_ = p.step;
    // The losses of the steps before the checkpoint, for distill_loss.
    for (const auto& [step, loss] : logged_losses(dir_ + "/metrics.jsonl"))
      if (step <= resumed_from_) loss_tail_.add(step, loss);
  }
  if (score_test_ && resumed_from_ == 0) log_->log(run_->setup.steps, dist_->curve_scalars());
}

TaskKind EvaluationDriver::task_kind() const {
  return distilling() ? TaskKind::kDistillShard : evaluate_.task_kind();
}

void EvaluationDriver::save(const std::string& path, bool with_optimizer) const {
  nn::TrainingState st;
  st.model = "latent_policy";
  st.params = dist_->params();
  st.step = dist_->steps_done();
  st.has_optimizer = with_optimizer;
  if (with_optimizer) st.optimizer = dist_->optimizer();
  nn::save_checkpoint(path, dist_->policy().store, st);
}

std::vector<int64_t> EvaluationDriver::next_batch() {
  if (distilling()) {
    step_start_ = Clock::now();
    return batch_.begin(dist_->steps_done());
  }
  if (!in_stage3_) {  // the policy the evaluation task reads (again after a restart)
    in_stage3_ = true;
    if (steps_ > 0) {
      fs::create_directories(spec_.evaluation().out_dir());
      save(jobs::evaluation_policy_file(spec_), false);
    }
  }
  return evaluate_.next_batch();
}

void EvaluationDriver::dispatch(const std::string& worker, const std::vector<int64_t>& tasks,
                                Outbox& out) {
  workers_used_.insert(worker);
  if (!distilling()) return evaluate_.dispatch(worker, tasks, out);
  const uint64_t n = dist_->params().size();
  batch_.send(out, job_id_, worker, task_kind(), tasks, spec_text_, n, 0,
              {{dist_->params().data(), n}});
}

int64_t EvaluationDriver::on_chunk(const ChunkView& c) {
  if (distilling()) return batch_.on_chunk(c).task;
  if (evaluate_.task_kind() != TaskKind::kEvaluateRollout || !c.error.empty() || c.task < 0)
    return evaluate_.on_chunk(c);
  // A rollout group's metrics, read before the task counts as done (a malformed result is
  // dropped and the task stays pending).
  const int input = static_cast<int>(c.task / kRolloutStride),
            group = static_cast<int>(c.task % kRolloutStride);
  if (group >= jobs::rollout_groups(run_->setup)) return evaluate_.on_chunk(c);  // refused there
  const int count = jobs::rollout_group_size(run_->setup, group);
  jobs::RolloutGroupResult r =
      rollout_group_from_metrics(c.metrics, count, "rollout task " + std::to_string(c.task));
  const int64_t task = evaluate_.on_chunk(c);
  if (task >= 0) rollouts_[{input, group}] = std::move(r);
  return task;
}

void EvaluationDriver::batch_done(Outbox& out) {
  if (!distilling()) return evaluate_.batch_done(out);
  const auto t0 = Clock::now();
  const jobs::DistillMetrics m = dist_->apply(batch_.reduce());
  const auto t1 = Clock::now();
  last_loss_ = m.loss;
  const int64_t done = dist_->steps_done();
  loss_tail_.add(done, m.loss);
  // Named and numbered as `laof train` logs them (after the stage-1 steps).
  log_->log(run_->setup.steps + done, {{"distill/loss", m.loss}, {"distill/lr", m.lr}});
  if (score_test_ && jobs::Distiller::curve_point(done, steps_))
    log_->log(run_->setup.steps + done, dist_->curve_scalars());
  const int64_t every = run_->setup.checkpoint_every;
  if (done == steps_ || (every > 0 && done % every == 0)) {
    const std::string file = "policy-" + std::to_string(done) + ".safetensors";
    save(dir_ + "/" + file, true);
    journal_.append("policy_checkpoint " + std::to_string(done) + " " + file);
  }
  if (done > resumed_from_ + 1) {  // the first step of a run carries the workers' set-up
    step_s_ += seconds(t1 - step_start_);
    aggregate_s_ += seconds(t1 - t0);
    ++timed_steps_;
  }
  distill_s_ += seconds(Clock::now() - step_start_);
}

std::string EvaluationDriver::batch_record() const {
  if (in_stage3_) return "";
  return step_record(dist_->steps_done(), last_loss_);
}

proto::JobDetails EvaluationDriver::details() const {
  const double n = timed_steps_ > 0 ? static_cast<double>(timed_steps_) : 1.0;
  proto::JobDetails d;
  d.set_distill_steps(static_cast<int32_t>(steps_));
  d.set_resumed_from(static_cast<int32_t>(resumed_from_));
  d.set_micro_shards(n_shards_);
  d.set_policy_floats(static_cast<int32_t>(dist_->params().size()));
  d.set_step_ms(rounded(1e3 * step_s_ / n, 3));
  d.set_aggregate_share(rounded(step_s_ > 0 ? aggregate_s_ / step_s_ : 0.0, 4));
  d.set_distill_seconds(rounded(distill_s_, 3));
  d.set_wall_seconds(rounded(seconds(Clock::now() - started_), 3));
  d.set_out_dir(spec_.evaluation().out_dir());
  add_ids(d.mutable_workers(), workers_used_);
  return d;
}

JobResultMsg EvaluationDriver::finish() {
  const std::string out = spec_.evaluation().out_dir();
  const std::string path = out + "/summary.textproto";
  proto::RunSummary sum;
  if (!google::protobuf::TextFormat::ParseFromString(io::read_file(path), &sum))
    throw std::runtime_error(path + ": not a RunSummary");
  if (steps_ > 0) {
    if (sum.policy_sha256() != io::sha256_floats(dist_->params()))
      throw std::runtime_error(path + ": the evaluation ran another policy than the distilled one");
    sum.set_distill_loss(static_cast<float>(loss_tail_.mean()));
    sum.set_distill_seconds(distill_s_);
  }
  // The rollouts, summarised in group order as run_training_job does (stage 3 wrote its
  // decoders only when it had labelled windows; otherwise there are none).
  const jobs::TrainingSetup& s = run_->setup;
  for (int input : jobs::stage3_inputs(s)) {
    std::vector<jobs::RolloutGroupResult> groups;
    for (int g = 0; g < jobs::rollout_groups(s); ++g) {
      auto it = rollouts_.find({input, g});
      if (it != rollouts_.end()) groups.push_back(it->second);
    }
    if (groups.empty()) continue;
    if (static_cast<int>(groups.size()) != jobs::rollout_groups(s))
      throw std::runtime_error("evaluation: " + std::to_string(groups.size()) + " of " +
                               std::to_string(jobs::rollout_groups(s)) +
                               " rollout groups of input " + std::to_string(input) + " came back");
    jobs::record_stage3_rollout(
        sum, s, input,
        jobs::rollout_summary(jobs::summarise_rollouts(run_->data->dataset().manifest(), groups)));
  }
  if (steps_ > 0 || !rollouts_.empty()) {
    std::string text;
    google::protobuf::TextFormat::PrintToString(sum, &text);
    io::write_file_atomic(path, text);
  }
  JobResultMsg r;
  r.job_id = job_id_;
  r.state = JobState::kDone;
  r.steps = steps_;
  r.final_loss = last_loss_;
  r.params_sha256 = sum.policy_sha256();
  r.checkpoint = out;
  return r;
}

}  // namespace laof::service
