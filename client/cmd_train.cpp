// `laof train JOB.textproto [key=value ...] [--out DIR] [--threads N] [--quiet]
//  [--from-checkpoint CKPT]`: runs a training job (all three stages) locally in one process
// with the code the workers run (compute/jobs/run.h). Results go to --out (default
// runs/<job name or file stem>). --from-checkpoint takes stage 1 from a checkpoint of the
// same spec (e.g. a service job's) and runs the probe and stages 2 and 3.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "jobs/job_spec.h"
#include "jobs/ppo_job.h"
#include "jobs/run.h"
#include "options.h"

namespace laof::cli {

namespace {

struct TrainOptions {
  std::string file, out, from;
  std::vector<std::string> overrides;
  int threads = 0;
  bool quiet = false;
};

// A ppo job (jobs/ppo.h): PPO from a stage-2 policy or from scratch, in this process.
int train_ppo(const proto::JobSpec& spec, const TrainOptions& opts, const std::string& file) {
  if (!opts.from.empty())
    throw std::invalid_argument(file +
                                ": --from-checkpoint is for training jobs; a ppo job names "
                                "its policy in policy_checkpoint");
  try {
    (void)jobs::ppo_config(spec);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(file + ": " + e.what());
  }
  jobs::PpoRunOptions o;
  o.out_dir = opts.out.empty() ? "runs/" + spec.name() : opts.out;
  o.threads = opts.threads;
  if (!opts.quiet)
    o.progress = [](const std::string& line) {
      std::printf("%s\n", line.c_str());
      std::fflush(stdout);
    };
  const proto::PpoSummary s = jobs::run_ppo_job(spec, o);
  std::printf(
      "\n%s: ppo %s, %lld environment steps in %.1f s; greedy normalised return %.3f +- %.3f "
      "before, %.3f +- %.3f after (%d episodes each; return %.2f -> %.2f); training episodes "
      "in the last tenth: return %.2f\nparams sha256 %s\nsummary: %s/summary.textproto\n",
      o.out_dir.c_str(), s.fine_tuned() ? "fine-tuned" : "from scratch",
      static_cast<long long>(s.env_steps()), s.wall_seconds(), s.eval_start().normalised_return(),
      s.eval_start().normalised_return_se(), s.eval_end().normalised_return(),
      s.eval_end().normalised_return_se(), s.eval_end().episodes(), s.eval_start().mean_return(),
      s.eval_end().mean_return(), s.train_return_last(), s.params_sha256().c_str(),
      o.out_dir.c_str());
  return 0;
}

int train(const TrainOptions& opts) {
  const std::string& file = opts.file;
  const std::vector<std::string>& overrides = opts.overrides;
  std::string out = opts.out;
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file + ": cannot read the job spec");
  std::stringstream ss;
  ss << in.rdbuf();
  proto::JobSpec spec = jobs::parse_spec(ss.str(), file);
  // A spec without a name is named after its file, before the overrides, so that a method
  // override makes the name (and the default run directory) "<stem>-<method>".
  if (spec.name().empty()) spec.set_name(std::filesystem::path(file).stem().string());
  jobs::apply_overrides(spec, overrides);
  if (spec.has_ppo()) return train_ppo(spec, opts, file);
  if (!spec.has_training())
    throw std::invalid_argument(file + ": not a training job (kind: " + jobs::job_kind(spec) +
                                "); `laof train` runs training and ppo jobs");
  // Check the spec before anything runs, so that its errors name the file.
  try {
    (void)jobs::training_setup(spec);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(file + (overrides.empty() ? "" : " (with key=value overrides)") +
                                ": " + e.what());
  }
  if (out.empty()) out = "runs/" + spec.name();
  jobs::RunOptions o;
  o.out_dir = out;
  o.threads = opts.threads;
  o.stage1_checkpoint = opts.from;
  if (!opts.quiet)
    o.progress = [](const std::string& line) {
      std::printf("%s\n", line.c_str());
      std::fflush(stdout);
    };
  const proto::RunSummary s = jobs::run_training_job(spec, o);
  if (s.probe_size() == 0) {  // bc: no stage 1, no probe; its own held-out accuracy
    std::printf(
        "\n%s: %s, %lld steps on true actions in %.1f s; held-out %s %.3f on %lld test "
        "windows",
        out.c_str(), s.method().c_str(), static_cast<long long>(s.distill_steps()),
        s.distill_seconds(), s.discrete_actions() ? "accuracy" : "MSE", s.bc_test_score(),
        static_cast<long long>(s.bc_test_windows()));
    if (s.discrete_actions()) std::printf(" (chance %.3f)", s.bc_test_chance());
    if (s.has_rollout())
      std::printf(
          "; rollouts (mean +- standard error over %d episodes): return %.2f +- %.2f, "
          "normalised %.3f +- %.3f, success %.2f +- %.2f",
          s.rollout().episodes(), s.rollout().mean_return(), s.rollout().mean_return_se(),
          s.rollout().normalised_return(), s.rollout().normalised_return_se(),
          s.rollout().success_rate(), s.rollout().success_rate_se());
    std::printf("; wall %.1f s\npolicy sha256 %s\nsummary: %s/summary.textproto\n",
                s.wall_seconds(), s.policy_sha256().c_str(), out.c_str());
    return 0;
  }
  const proto::ProbePoint& p = s.probe(s.probe_size() - 1);
  std::printf("\n%s: %s (%s), %lld stage-1 steps in %.1f s", out.c_str(), s.method().c_str(),
              s.latent().c_str(), static_cast<long long>(s.stage1_steps()), s.stage1_seconds());
  if (s.discrete_actions())
    std::printf(
        "; probe held-out accuracy %.3f on %d test windows (floor: random-init IDM %.3f; chance "
        "%.3f; authors' protocol, fit on the scored windows, %.3f)",
        p.held_out(), p.n_held_out(), s.floor().held_out(), p.chance(), p.authors());
  else
    std::printf(
        "; probe held-out MSE %.5f on %d test windows (floor: random-init IDM %.5f; "
        "authors' protocol %.5f)",
        p.held_out(), p.n_held_out(), s.floor().held_out(), p.authors());
  if (p.distinct_latents() > 0)
    std::printf("; codebook: %d distinct latents, %d dead codes", p.distinct_latents(),
                p.dead_codes());
  if (s.distill_test_windows() > 0)
    std::printf("; stage 2 test MSE %.5f, ratio %.3f to the latent's variance %.5f",
                s.distill_test_mse(), s.distill_test_mse_ratio(), s.distill_test_variance());
  if (s.has_rollout())
    std::printf(
        "; rollouts (mean +- standard error over %d episodes): normalised return %.3f +- %.3f, "
        "success %.2f +- %.2f",
        s.rollout().episodes(), s.rollout().normalised_return(), s.rollout().normalised_return_se(),
        s.rollout().success_rate(), s.rollout().success_rate_se());
  std::printf("; wall %.1f s\nparams sha256 %s\nsummary: %s/summary.textproto\n", s.wall_seconds(),
              s.params_sha256().c_str(), out.c_str());
  return 0;
}

}  // namespace

void add_train(CLI::App& laof, Command& run) {
  auto o = std::make_shared<TrainOptions>();
  CLI::App& t = *laof.add_subcommand(
      "train",
      "run a training job (all three stages) or a ppo job in this process, as the workers do");
  t.add_option("JOB.textproto", o->file, "the job spec")->required();
  t.add_option("key=value", o->overrides, "overrides of spec fields, e.g. steps=3000")
      ->default_str("")
      ->check(CLI::Validator(
          [](std::string& a) {
            return a.find('=') != std::string::npos
                       ? std::string()
                       : "'" + a + "' is neither an option nor key=value";
          },
          "", "key=value"));
  t.add_option("--out", o->out, "output directory (default: runs/<job name or file stem>)")
      ->type_name("DIR");
  t.add_option("--threads", o->threads, "compute threads (default: the spec's)")
      ->type_name("N")
      ->check(at_least(1))
      ->default_str("");
  t.add_flag("--quiet", o->quiet, "no progress lines");
  t.add_option("--from-checkpoint", o->from,
               "take stage 1 from this checkpoint of the same spec, run the probe and stages 2-3")
      ->type_name("CKPT");
  t.callback([&run, o] { run = [o] { return train(*o); }; });
}

}  // namespace laof::cli
