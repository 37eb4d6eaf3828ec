// PpoJob in one process (jobs/ppo.h run_ppo_job): defaults, the checkpoint, the loop, the logs.
#include <google/protobuf/text_format.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "io/atomic_file.h"
#include "io/run_log.h"
#include "io/sha256.h"
#include "jobs/dataset_batches.h"
#include "jobs/latent_policy.h"
#include "jobs/ppo.h"
#include "jobs/text.h"
#include "nn/checkpoint.h"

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
  // No stage is run from it: an unset stage-1 step count only has to pass the checks.
  if (t.training().steps() == 0) t.mutable_training()->set_steps(1);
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

proto::PpoSummary run_ppo_job(const proto::JobSpec& spec, const PpoRunOptions& o) {
  if (o.out_dir.empty()) throw std::invalid_argument("run_ppo_job: no output directory");
  const auto t0 = Clock::now();
  auto say = [&](const std::string& line) {
    if (o.progress) o.progress(line);
  };
  const PpoConfig c = ppo_config(spec);
  const TrainingSetup setup0 = training_setup(ppo_training_spec(spec));
  BatchData data(setup0);
  const TrainingSetup s = data.resolved(setup0);
  require(s.model.action_dim == 0, "the dataset's actions are continuous; PPO here is discrete");
  const int threads = o.threads > 0 ? o.threads : s.train.threads;
  const proto::PpoJob& p = spec.ppo();
  const data::Manifest& man = data.dataset().manifest();
  require(!man.env.empty(), data.dataset().dir() + ": the manifest names no environment");
  Ppo ppo(s.model, s.model.num_actions, c,
          task_env_factory(man.env, man.knobs, p.max_episode_steps()), threads);

  std::filesystem::create_directories(o.out_dir);
  proto::PpoSummary sum;
  sum.set_name(spec.name());
  proto::PpoJob& r = *sum.mutable_resolved();
  r = p;
  r.set_env_steps(c.iterations * ppo.samples_per_iteration());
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
  io::write_file_atomic(o.out_dir + "/spec.textproto", text);

  if (!p.policy_checkpoint().empty()) {
    const LatentPolicy policy(data.resolved(s).model, static_cast<int>(data.instructions().size()));
    const nn::TrainingState st = nn::load_checkpoint(p.policy_checkpoint(), policy.store);
    sum.set_fine_tuned(true);
    sum.set_slots_loaded(ppo.load_by_name(policy.store, st.params));
    require(sum.slots_loaded() > 0,
            p.policy_checkpoint() + " shares no parameter with the network");
    say("ppo: fine-tuning " + p.policy_checkpoint() + " (" + std::to_string(sum.slots_loaded()) +
        " parameter slots loaded; new action and value heads)");
  } else {
    say("ppo: from scratch");
  }
  say("ppo: " + std::to_string(c.iterations) + " iterations of " + std::to_string(c.envs) +
      " environments x " + std::to_string(c.horizon) + " steps (" +
      std::to_string(c.iterations * ppo.samples_per_iteration()) + " environment steps) in " +
      man.env + ", " + std::to_string(c.epochs) + " epochs of " + std::to_string(c.minibatches) +
      " minibatches, on " + std::to_string(threads) + " threads");

  io::RunLog log(o.out_dir);
  auto evaluate = [&](int64_t env_steps) {
    const RolloutResult rr = run_rollouts(
        data, s, [&](const nn::Tensor& obs, const std::vector<int>&) { return ppo.logits(obs); },
        threads);
    log.log(env_steps, {{"eval/mean_return", rr.mean_return},
                        {"eval/normalised_return", rr.normalised_return},
                        {"eval/normalised_return_se", rr.normalised_return_se}});
    say("  greedy evaluation at " + std::to_string(env_steps) + " environment steps (" +
        std::to_string(rr.episodes) + " episodes): return " + fmt("%.2f", rr.mean_return) + " +- " +
        fmt("%.2f", rr.mean_return_se) + ", normalised " + fmt("%.3f", rr.normalised_return) +
        " +- " + fmt("%.3f", rr.normalised_return_se));
    return rollout_summary(rr);
  };
  *sum.mutable_eval_start() = evaluate(0);
  const int64_t last_from = c.iterations - std::max<int64_t>(1, c.iterations / 10);
  double last_sum = 0.0;
  int64_t last_n = 0;
  const int64_t every = std::max<int64_t>(1, c.iterations / 20);
  while (ppo.iterations_done() < c.iterations) {
    const PpoIteration it = ppo.iterate();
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
    log.log(it.env_steps, scalars);
    if (it.iteration > last_from && it.episodes_ended > 0) {
      last_sum += it.mean_episode_return * it.episodes_ended;
      last_n += it.episodes_ended;
    }
    if (it.iteration % every == 0 || it.iteration == c.iterations)
      say("  iteration " + std::to_string(it.iteration) + "/" + std::to_string(c.iterations) +
          " (" + std::to_string(it.env_steps) + " steps): episode return " +
          fmt("%.2f", it.mean_episode_return) + " over " + std::to_string(it.episodes_ended) +
          " episodes, entropy " + fmt("%.3f", it.stats.entropy) + ", kl " +
          fmt("%.4f", it.stats.approx_kl) + ", clip " + fmt("%.3f", it.stats.clip_fraction) + " (" +
          fmt("%.0f", std::chrono::duration<double>(Clock::now() - t0).count()) + " s)");
    if (p.eval_every() > 0 && it.iteration % p.eval_every() == 0 && it.iteration < c.iterations)
      evaluate(it.env_steps);
  }
  sum.set_iterations(c.iterations);
  sum.set_env_steps(c.iterations * ppo.samples_per_iteration());
  *sum.mutable_eval_end() = evaluate(sum.env_steps());
  sum.set_train_return_last(last_n > 0 ? last_sum / static_cast<double>(last_n)
                                       : std::numeric_limits<double>::quiet_NaN());
  sum.set_params_sha256(io::sha256_floats(ppo.params()));
  nn::TrainingState st;
  st.model = "ppo";
  st.params = ppo.params();
  st.step = c.iterations;
  nn::save_checkpoint(o.out_dir + "/ppo.safetensors", ppo.net().store, st);
  sum.set_wall_seconds(std::chrono::duration<double>(Clock::now() - t0).count());
  std::string out;
  google::protobuf::TextFormat::PrintToString(sum, &out);
  io::write_file_atomic(o.out_dir + "/summary.textproto", out);
  return sum;
}

}  // namespace laof::jobs
