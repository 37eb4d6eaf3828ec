// A PpoJob (jobs/ppo_job.h): defaults, the checkpoint, the parts, the logs, the summary.
#include "jobs/ppo_job.h"

#include <google/protobuf/text_format.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "io/atomic_file.h"
#include "io/files.h"
#include "io/run_log.h"
#include "io/sha256.h"
#include "jobs/dataset_batches.h"
#include "jobs/latent_policy.h"
#include "jobs/text.h"
#include "nn/checkpoint.h"
#include "nn/parallel.h"

namespace laof::jobs {
namespace {

using Clock = std::chrono::steady_clock;

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("ppo: " + what);
}

template <class T>
T positive_or(T v, T d, const char* field) {
  require(!(v < T(0)) && std::isfinite(static_cast<double>(v)),
          std::string(field) + " must be positive (0 or unset: the default)");
  return v == T(0) ? d : v;
}

}  // namespace

proto::JobSpec ppo_training_spec(const proto::JobSpec& spec) {
  if (!spec.has_ppo())
    throw std::invalid_argument(std::string("not a ppo job (kind: ") + job_kind(spec) + ")");
  proto::JobSpec t;
  t.set_name(spec.name());
  *t.mutable_training() = spec.ppo().training();
  // No stage is run from it: an unset stage-1 step count (and bc's stage-2 one) only has to
  // pass the checks.
  if (t.training().steps() == 0) t.mutable_training()->set_steps(1);
  if (t.training().model().method() == "bc" && t.training().distill().steps() == 0)
    t.mutable_training()->mutable_distill()->set_steps(1);
  return t;
}

PpoConfig ppo_config(const proto::JobSpec& spec) {
  const TrainingSetup s = training_setup(ppo_training_spec(spec));
  require(!s.data.synthetic, "training.data.dataset_dir is required (the environment)");
  const proto::PpoJob& p = spec.ppo();
  PpoConfig c;
  c.envs = positive_or(p.envs(), 32, "envs");
  c.horizon = positive_or(p.horizon(), 128, "horizon");
  c.epochs = positive_or(p.epochs(), 3, "epochs");
  c.minibatches = positive_or(p.minibatches(), 4, "minibatches");
  c.micro_shards = s.train.micro_shards;
  c.lr = positive_or(p.lr(), 5e-4f, "lr");
  c.gamma = positive_or(p.gamma(), 0.99f, "gamma");
  c.gae_lambda = positive_or(p.gae_lambda(), 0.95f, "gae_lambda");
  c.loss.clip = positive_or(p.clip(), 0.2f, "clip");
  c.loss.vf_coef = positive_or(p.vf_coef(), 0.5f, "vf_coef");
  c.loss.ent_coef = positive_or(p.ent_coef(), 0.01f, "ent_coef");
  c.max_grad_norm = positive_or(p.max_grad_norm(), 0.5f, "max_grad_norm");
  require(c.gamma <= 1.f && c.gae_lambda <= 1.f, "gamma and gae_lambda must be in (0, 1]");
  require(p.max_episode_steps() >= 0 && p.eval_every() >= 0,
          "max_episode_steps and eval_every must be >= 0");
  const int64_t steps = positive_or<int64_t>(p.env_steps(), int64_t{1} << 20, "env_steps");
  const int64_t per = static_cast<int64_t>(c.envs) * c.horizon;
  c.iterations = (steps + per - 1) / per;
  c.seed = s.train.seed;
  return c;
}

PpoContext::PpoContext(const proto::JobSpec& spec) : config(ppo_config(spec)) {
  const TrainingSetup setup0 = training_setup(ppo_training_spec(spec));
  data = std::make_unique<BatchData>(setup0);
  setup = data->resolved(setup0);
  require(setup.model.action_dim == 0,
          "the dataset's actions are continuous; PPO here is discrete");
  const data::Manifest& man = data->dataset().manifest();
  require(!man.env.empty(), data->dataset().dir() + ": the manifest names no environment");
  make_env = task_env_factory(man.env, man.knobs, spec.ppo().max_episode_steps());
  num_actions = setup.model.num_actions;
}

RolloutGroupResult ppo_eval_group(PpoContext& ctx, const PpoModel& model, const float* params,
                                  int group) {
  return rollout_group(
      *ctx.data, ctx.setup,
      [&](const nn::Tensor& obs, const std::vector<int>&) { return model.logits(params, obs); },
      group);
}

namespace {
double now_s() {
  return std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
}
}  // namespace

PpoJobRun::PpoJobRun(const proto::JobSpec& spec, const std::string& out_dir, int threads,
                     Progress progress)
    : ctx_(spec), out_dir_(out_dir), say_(std::move(progress)), started_s_(now_s()) {
  if (out_dir_.empty()) throw std::invalid_argument("ppo: no output directory");
  const PpoConfig& c = ctx_.config;
  const TrainingSetup& s = ctx_.setup;
  threads_ = threads > 0 ? threads : s.train.threads;
  const proto::PpoJob& p = spec.ppo();
  ppo_ = std::make_unique<Ppo>(s.model, ctx_.num_actions, c, ctx_.make_env, threads_);
  std::filesystem::create_directories(out_dir_);
  sum_.set_name(spec.name());
  proto::PpoJob& r = *sum_.mutable_resolved();
  r = p;
  r.set_env_steps(c.iterations * ppo_->samples_per_iteration());
  r.set_envs(c.envs);
  r.set_horizon(c.horizon);
  r.set_epochs(c.epochs);
  r.set_minibatches(c.minibatches);
  r.set_lr(c.lr);
  r.set_gamma(c.gamma);
  r.set_gae_lambda(c.gae_lambda);
  r.set_clip(c.loss.clip);
  r.set_vf_coef(c.loss.vf_coef);
  r.set_ent_coef(c.loss.ent_coef);
  r.set_max_grad_norm(c.max_grad_norm);
  std::string text;
  google::protobuf::TextFormat::PrintToString(r, &text);
  io::write_file_atomic(out_dir_ + "/spec.textproto", text);
  auto say = [&](const std::string& line) {
    if (say_) say_(line);
  };
  if (!p.policy_checkpoint().empty()) {
    const bool bc = methods::traits(s.model.method).behaviour_cloning;
    const LatentPolicy policy(s.model, static_cast<int>(ctx_.data->instructions().size()),
                              bc ? action_outputs(s.model) : 0);
    const nn::TrainingState st = nn::load_checkpoint(p.policy_checkpoint(), policy.store);
    sum_.set_fine_tuned(true);
    sum_.set_slots_loaded(ppo_->load_by_name(policy.store, st.params));
    require(sum_.slots_loaded() > 0,
            p.policy_checkpoint() + " shares no parameter with the network");
    say("ppo: fine-tuning " + p.policy_checkpoint() + " (" + std::to_string(sum_.slots_loaded()) +
        " parameter slots loaded; new " + (bc ? "value head" : "action and value heads") + ")");
  } else {
    say("ppo: from scratch");
  }
  say("ppo: " + std::to_string(c.iterations) + " iterations of " + std::to_string(c.envs) +
      " environments x " + std::to_string(c.horizon) + " steps (" +
      std::to_string(c.iterations * ppo_->samples_per_iteration()) + " environment steps) in " +
      ctx_.data->dataset().manifest().env + ", " + std::to_string(c.epochs) + " epochs of " +
      std::to_string(c.minibatches) + " minibatches");
  log_ = std::make_unique<io::RunLog>(out_dir_);
}

void PpoJobRun::record_evaluation(const std::vector<RolloutGroupResult>& groups) {
  if (!eval_due_) throw std::logic_error("ppo: an evaluation that is not due");
  const RolloutResult rr = summarise_rollouts(ctx_.data->dataset().manifest(), groups);
  const int64_t env_steps = ppo_->iterations_done() * ppo_->samples_per_iteration();
  log_->log(env_steps, {{"eval/mean_return", rr.mean_return},
                        {"eval/normalised_return", rr.normalised_return},
                        {"eval/normalised_return_se", rr.normalised_return_se}});
  if (say_)
    say_("  greedy evaluation at " + std::to_string(env_steps) + " environment steps (" +
         std::to_string(rr.episodes) + " episodes): return " + fmt("%.2f", rr.mean_return) +
         " +- " + fmt("%.2f", rr.mean_return_se) + ", normalised " +
         fmt("%.3f", rr.normalised_return) + " +- " + fmt("%.3f", rr.normalised_return_se));
  if (evaluations_++ == 0) *sum_.mutable_eval_start() = rollout_summary(rr);
  if (ppo_->iterations_done() == iterations()) *sum_.mutable_eval_end() = rollout_summary(rr);
  eval_due_ = false;
}

void PpoJobRun::record_iteration(const PpoIteration& it) {
  if (eval_due_) throw std::logic_error("ppo: an iteration before the evaluation due");
  const int64_t n = iterations();
  std::vector<std::pair<std::string, double>> scalars = {
      {"ppo/loss", it.loss},
      {"ppo/policy_loss", it.stats.policy},
      {"ppo/value_loss", it.stats.value},
      {"ppo/entropy", it.stats.entropy},
      {"ppo/approx_kl", it.stats.approx_kl},
      {"ppo/clip_fraction", it.stats.clip_fraction},
      {"ppo/lr", it.lr},
      {"ppo/grad_norm", it.grad_norm},
      {"ppo/episodes", it.episodes_ended}};
  if (it.episodes_ended > 0) scalars.push_back({"ppo/episode_return", it.mean_episode_return});
  log_->log(it.env_steps, scalars);
  const int64_t last_from = n - std::max<int64_t>(1, n / 10);
  if (it.iteration > last_from && it.episodes_ended > 0) {
    last_sum_ += it.mean_episode_return * it.episodes_ended;
    last_n_ += it.episodes_ended;
  }
  const int64_t every = std::max<int64_t>(1, n / 20);
  if (say_ && (it.iteration % every == 0 || it.iteration == n))
    say_("  iteration " + std::to_string(it.iteration) + "/" + std::to_string(n) + " (" +
         std::to_string(it.env_steps) + " steps): episode return " +
         fmt("%.2f", it.mean_episode_return) + " over " + std::to_string(it.episodes_ended) +
         " episodes, entropy " + fmt("%.3f", it.stats.entropy) + ", kl " +
         fmt("%.4f", it.stats.approx_kl) + ", clip " + fmt("%.3f", it.stats.clip_fraction) + " (" +
         fmt("%.0f", now_s() - started_s_) + " s)");
  const int every_eval = sum_.resolved().eval_every();
  eval_due_ = it.iteration == n || (every_eval > 0 && it.iteration % every_eval == 0);
}

proto::PpoSummary PpoJobRun::finish() {
  if (!finished()) throw std::logic_error("ppo: finish() before the job's last evaluation");
  proto::PpoSummary sum = sum_;
  const PpoConfig& c = ctx_.config;
  sum.set_iterations(c.iterations);
  sum.set_env_steps(c.iterations * ppo_->samples_per_iteration());
  sum.set_train_return_last(last_n_ > 0 ? last_sum_ / static_cast<double>(last_n_)
                                        : std::numeric_limits<double>::quiet_NaN());
  sum.set_params_sha256(io::sha256_floats(ppo_->params()));
  nn::TrainingState st;
  st.model = "ppo";
  st.params = ppo_->params();
  st.step = c.iterations;
  nn::save_checkpoint(out_dir_ + "/ppo.safetensors", ppo_->net().store, st);
  sum.set_wall_seconds(now_s() - started_s_);
  std::string out;
  google::protobuf::TextFormat::PrintToString(sum, &out);
  io::write_file_atomic(out_dir_ + "/summary.textproto", out);
  return sum;
}

void PpoJobRun::run_here() {
  while (!finished()) {
    if (eval_due_) {
      std::vector<RolloutGroupResult> groups(static_cast<size_t>(eval_groups()));
      const Ppo& ppo = *ppo_;
      nn::parallel_for(static_cast<int>(groups.size()), threads_, [&](int g) {
        groups[static_cast<size_t>(g)] = ppo_eval_group(ctx_, ppo.model(), ppo.params().data(), g);
      });
      record_evaluation(groups);
      continue;
    }
    record_iteration(ppo_->iterate());
  }
}

void PpoJobRun::save(const std::string& base) const {
  nn::TrainingState st;
  st.model = "ppo";
  st.params = ppo_->params();
  st.has_optimizer = true;
  st.optimizer = ppo_->optimizer();
  st.step = ppo_->iterations_done();
  nn::save_checkpoint(base + ".safetensors", ppo_->net().store, st);
  proto::PpoState s;
  s.set_iterations_done(ppo_->iterations_done());
  for (const PpoCopy& c : ppo_->all_copies()) {
    proto::PpoState::Copy* p = s.add_copies();
    p->set_episode(c.episode);
    for (int a : c.actions) p->add_actions(a);
  }
  s.set_evaluation_due(eval_due_);
  s.set_evaluations(evaluations_);
  s.set_train_return_sum(last_sum_);
  s.set_train_return_episodes(last_n_);
  *s.mutable_summary() = sum_;
  const std::string metrics = out_dir_ + "/metrics.jsonl";
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(metrics, ec);
  s.set_metrics_bytes(ec ? 0 : static_cast<int64_t>(bytes));
  s.set_params_sha256(io::sha256_floats(ppo_->params()));
  std::string text;
  google::protobuf::TextFormat::PrintToString(s, &text);
  io::write_file_atomic(base + ".state.textproto", text);
}

void PpoJobRun::resume(const std::string& base) {
  const std::string state_file = base + ".state.textproto";
  proto::PpoState s;
  if (!google::protobuf::TextFormat::ParseFromString(io::read_file(state_file), &s))
    throw std::runtime_error(state_file + ": not a PpoState");
  nn::TrainingState st = nn::load_checkpoint(base + ".safetensors", ppo_->net().store);
  if (!st.has_optimizer || st.step != s.iterations_done() ||
      io::sha256_floats(st.params) != s.params_sha256())
    throw std::runtime_error(base + ".safetensors: not the state of " + state_file +
                             " (iterations, optimizer or parameters differ)");
  std::vector<PpoCopy> copies;
  for (const proto::PpoState::Copy& c : s.copies())
    copies.push_back({c.episode(), std::vector<int>(c.actions().begin(), c.actions().end())});
  try {
    ppo_->restore(std::move(st.params), std::move(st.optimizer), std::move(copies),
                  s.iterations_done());
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(state_file + ": " + e.what());
  }
  eval_due_ = s.evaluation_due();
  evaluations_ = s.evaluations();
  last_sum_ = s.train_return_sum();
  last_n_ = s.train_return_episodes();
  const proto::PpoJob resolved = sum_.resolved();
  sum_ = s.summary();
  *sum_.mutable_resolved() = resolved;
  // The log as it was at the save: lines after it are written again.
  log_.reset();
  const std::string metrics = out_dir_ + "/metrics.jsonl";
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(metrics, ec);
  if (ec || static_cast<int64_t>(bytes) < s.metrics_bytes())
    throw std::runtime_error(metrics + ": shorter than at the save in " + state_file);
  std::filesystem::resize_file(metrics, static_cast<uintmax_t>(s.metrics_bytes()));
  log_ = std::make_unique<io::RunLog>(out_dir_);
  if (say_)
    say_("ppo: resumed after " + std::to_string(s.iterations_done()) + " iterations from " + base);
}

proto::PpoSummary run_ppo_job(const proto::JobSpec& spec, const PpoRunOptions& o) {
  if (o.out_dir.empty()) throw std::invalid_argument("run_ppo_job: no output directory");
  PpoJobRun run(spec, o.out_dir, o.threads, o.progress);
  run.run_here();
  return run.finish();
}

}  // namespace laof::jobs
