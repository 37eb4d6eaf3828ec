// `laof train JOB.textproto [key=value ...] [--out DIR] [--threads N] [--quiet]
//  [--from-checkpoint CKPT]`: runs a training job (all three stages) locally in one process
// with the code the workers run (compute/jobs/run.h). Results go to --out (default
// runs/<job name or file stem>). --from-checkpoint takes stage 1 from a checkpoint of the
// same spec (e.g. a service job's) and runs the probe and stages 2 and 3.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "commands.h"
#include "jobs/job_spec.h"
#include "jobs/run.h"

namespace laof::cli {

int cmd_train(const Args& args) {
  std::string file, out, from;
  std::vector<std::string> overrides;
  int threads = 0;
  bool quiet = false;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--out" && i + 1 < args.size()) {
      out = args[++i];
    } else if (a == "--threads" && i + 1 < args.size()) {
      threads = std::stoi(args[++i]);
      if (threads < 1) throw std::invalid_argument("--threads must be >= 1");
    } else if (a == "--from-checkpoint" && i + 1 < args.size()) {
      from = args[++i];
    } else if (a == "--quiet") {
      quiet = true;
    } else if (a.rfind("--", 0) == 0) {
      throw std::invalid_argument("laof train: unknown option '" + a + "'");
    } else if (file.empty()) {
      file = a;
    } else if (a.find('=') != std::string::npos) {
      overrides.push_back(a);
    } else {
      throw std::invalid_argument("laof train: '" + a + "' is neither an option nor key=value");
    }
  }
  if (file.empty())
    throw std::invalid_argument(
        "usage: laof train JOB.textproto [key=value ...] [--out DIR] [--threads N] [--quiet] "
        "[--from-checkpoint CKPT]");
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file + ": cannot read the job spec");
  std::stringstream ss;
  ss << in.rdbuf();
  proto::JobSpec spec = jobs::parse_spec(ss.str(), file);
  jobs::apply_overrides(spec, overrides);
  if (!spec.has_training())
    throw std::invalid_argument(file + ": not a training job (kind: " + jobs::job_kind(spec) +
                                "); `laof train` runs training jobs");
  // Check the spec before anything runs, so that its errors name the file.
  try {
    (void)jobs::training_setup(spec);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(file + (overrides.empty() ? "" : " (with key=value overrides)") +
                                ": " + e.what());
  }
  if (out.empty())
    out =
        "runs/" + (spec.name().empty() ? std::filesystem::path(file).stem().string() : spec.name());
  jobs::RunOptions o;
  o.out_dir = out;
  o.threads = threads;
  o.stage1_checkpoint = from;
  if (!quiet)
    o.progress = [](const std::string& line) {
      std::printf("%s\n", line.c_str());
      std::fflush(stdout);
    };
  const proto::RunSummary s = jobs::run_training_job(spec, o);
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
  if (s.has_rollout())
    std::printf("; rollouts: normalised return %.3f, success %.2f", s.rollout().normalised_return(),
                s.rollout().success_rate());
  std::printf("; wall %.1f s\nparams sha256 %s\nsummary: %s/summary.textproto\n", s.wall_seconds(),
              s.params_sha256().c_str(), out.c_str());
  return 0;
}

}  // namespace laof::cli
