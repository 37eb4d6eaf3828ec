// `laof dataset generate ...` and `laof dataset info DIR`: synthetic datasets in the paper's
// HDF5 layout (compute/envs/generate.h, compute/data/dataset.h).
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "envs/generate.h"
#include "envs/knobs.h"
#include "envs/tasks.h"

namespace laof::cli {
namespace {

void usage() {
  std::printf(
      "usage: laof dataset generate --env TASK --episodes N --seed S --out DIR [options]\n"
      "       laof dataset info DIR\n"
      "generate options:\n"
      "  --test-fraction F      fraction of episodes in the test split (default 0.1)\n"
      "  --epsilon E            the expert's random-action probability (default 0.1)\n"
      "  --threads N            episodes generated in parallel (same result; default 1)\n"
      "  --episodes-per-file K  trajectories per HDF5 file (default 32)\n"
      "  --levels M             episodes to measure random/expert returns (default 32, 0: off)\n"
      "  --min-return R         keep only episodes with return >= R (as the paper's filter)\n"
      "  --no-gt                do not write gt_mask / gt_flow\n"
      "  --store-render         also write the render-size frames (obs_render)\n"
      "  --overwrite            replace a dataset already in DIR\n"
      "  --gzip L               gzip level 0..9 (default 4)\n"
      "knobs (envs/knobs.h; defaults per task, see envs/tasks.h):\n");
  for (const auto& [name, help] : envs::knob_help()) {
    std::string opt = "--" + name;
    std::replace(opt.begin(), opt.end(), '_', '-');
    std::printf("  %-22s %s\n", (opt + " V").c_str(), help.c_str());
  }
  std::printf("tasks:");
  for (const auto& t : envs::all_tasks()) std::printf(" %s", t.name.c_str());
  std::printf("\n");
}

std::string need_value(const Args& a, size_t& i) {
  if (i + 1 >= a.size()) throw std::invalid_argument("laof dataset: " + a[i] + " needs a value");
  return a[++i];
}

double to_double(const std::string& opt, const std::string& v) {
  size_t used = 0;
  double x = 0;
  try {
    x = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != v.size())
    throw std::invalid_argument(opt + ": '" + v + "' is not a number");
  return x;
}

long long to_int(const std::string& opt, const std::string& v) {
  size_t used = 0;
  long long x = 0;
  try {
    x = std::stoll(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != v.size())
    throw std::invalid_argument(opt + ": '" + v + "' is not an integer");
  return x;
}

// A progress bar when stderr is a terminal, plain lines (about every 10 %) otherwise.
class Progress {
 public:
  Progress() : tty_(::isatty(STDERR_FILENO) != 0) {}
  void operator()(const envs::GenerateProgress& p) {
    if (std::string(p.phase) == "levels") {
      end();
      std::fprintf(stderr, "measuring random / expert return levels ...\n");
      return;
    }
    const double fps = p.seconds > 0 ? p.frames / p.seconds : 0;
    if (tty_) {
      constexpr int kWidth = 30;
      const int fill = p.episodes_total ? kWidth * p.episodes_done / p.episodes_total : kWidth;
      std::string bar(static_cast<size_t>(fill), '#');
      bar.resize(kWidth, '.');
      // \x1b[K clears the rest of the line: the line gets shorter when frames/s loses a digit,
      // which left the old line's last characters behind ("... 999 frames/ss").
      std::fprintf(stderr, "\r[%s] %d/%d episodes  %lld frames  %.0f frames/s\x1b[K", bar.c_str(),
                   p.episodes_done, p.episodes_total, static_cast<long long>(p.frames), fps);
      std::fflush(stderr);
      open_ = true;
      if (p.episodes_done == p.episodes_total) end();
    } else {
      const int step = std::max(1, p.episodes_total / 10);
      if (p.episodes_done % step == 0 || p.episodes_done == p.episodes_total)
        std::fprintf(stderr, "generated %d/%d episodes, %lld frames, %.0f frames/s\n",
                     p.episodes_done, p.episodes_total, static_cast<long long>(p.frames), fps);
    }
  }
  void end() {
    if (open_) std::fprintf(stderr, "\n");
    open_ = false;
  }

 private:
  bool tty_;
  bool open_ = false;
};

int generate(const Args& a) {
  envs::GenerateOptions o;
  bool have_env = false, have_episodes = false, have_seed = false;
  for (size_t i = 0; i < a.size(); ++i) {
    const std::string& opt = a[i];
    if (opt == "-h" || opt == "--help") {
      usage();
      return 0;
    }
    if (opt.rfind("--", 0) != 0)
      throw std::invalid_argument("laof dataset generate: unexpected '" + opt + "'");
    std::string name = opt.substr(2);
    std::replace(name.begin(), name.end(), '-', '_');
    if (name == "no_gt") {
      o.ground_truth = false;
    } else if (name == "store_render") {
      o.store_render = true;
    } else if (name == "overwrite") {
      o.overwrite = true;
    } else if (name == "env") {
      o.env = need_value(a, i);
      envs::task_info(o.env);  // fails early on a bad name
      have_env = true;
    } else if (name == "episodes") {
      const long long n = to_int(opt, need_value(a, i));
      if (n < 1 || n > 100000000) throw std::invalid_argument("--episodes must be in 1..1e8");
      o.episodes = static_cast<int>(n);
      have_episodes = true;
    } else if (name == "seed") {
      const long long s = to_int(opt, need_value(a, i));
      if (s < 0) throw std::invalid_argument("--seed must be >= 0");
      o.seed = static_cast<uint64_t>(s);
      have_seed = true;
    } else if (name == "out") {
      o.out_dir = need_value(a, i);
    } else if (name == "test_fraction") {
      o.test_fraction = to_double(opt, need_value(a, i));
    } else if (name == "epsilon") {
      o.epsilon = to_double(opt, need_value(a, i));
    } else if (name == "threads") {
      const long long t = to_int(opt, need_value(a, i));
      if (t < 1 || t > 256) throw std::invalid_argument("--threads must be in 1..256");
      o.threads = static_cast<int>(t);
    } else if (name == "episodes_per_file") {
      const long long k = to_int(opt, need_value(a, i));
      if (k < 1 || k > 1000000) throw std::invalid_argument("--episodes-per-file must be >= 1");
      o.episodes_per_file = static_cast<int>(k);
    } else if (name == "levels") {
      const long long k = to_int(opt, need_value(a, i));
      if (k < 0 || k > 100000) throw std::invalid_argument("--levels must be in 0..100000");
      o.level_episodes = static_cast<int>(k);
    } else if (name == "min_return") {
      o.min_return = to_double(opt, need_value(a, i));
    } else if (name == "gzip") {
      const long long k = to_int(opt, need_value(a, i));
      if (k < 0 || k > 9) throw std::invalid_argument("--gzip must be in 0..9");
      o.gzip_level = static_cast<int>(k);
    } else if (envs::knob_help().count(name)) {
      envs::set_knob(o.knobs, name, need_value(a, i));
    } else {
      throw std::invalid_argument("laof dataset generate: unknown option '" + opt +
                                  "' (laof dataset generate --help)");
    }
  }
  if (!have_env || !have_episodes || !have_seed || o.out_dir.empty())
    throw std::invalid_argument(
        "laof dataset generate: --env, --episodes, --seed and --out are required");
  Progress progress;
  const envs::GenerateSummary s =
      envs::generate_dataset(o, [&](const envs::GenerateProgress& p) { progress(p); });
  progress.end();
  std::printf(
      "wrote %s: %d episodes (%d train, %d test), %lld frames, %d files in %.1f s (%.0f "
      "frames/s)\n",
      o.out_dir.c_str(), s.episodes, s.train_episodes, s.test_episodes,
      static_cast<long long>(s.frames), s.files, s.seconds, s.frames / std::max(1e-9, s.seconds));
  if (s.played > s.episodes)
    std::printf("played %lld episodes to keep %d with return >= %g\n",
                static_cast<long long>(s.played), s.episodes, o.min_return);
  std::printf("mean return %.3f", s.mean_return);
  if (o.level_episodes > 0)
    std::printf("; levels over %d episodes: random %.3f, expert %.3f", s.levels.episodes,
                s.levels.random, s.levels.expert);
  std::printf("\n");
  return 0;
}

struct Stats {
  double n = 0, sum = 0, sum2 = 0, mn = INFINITY, mx = -INFINITY;
  void add(double x) {
    n += 1;
    sum += x;
    sum2 += x * x;
    mn = std::min(mn, x);
    mx = std::max(mx, x);
  }
  double mean() const { return n ? sum / n : 0; }
  double stdev() const { return n ? std::sqrt(std::max(0.0, sum2 / n - mean() * mean())) : 0; }
};

int info(const Args& a) {
  if (a.size() != 1) throw std::invalid_argument("usage: laof dataset info DIR");
  const data::Dataset ds = data::Dataset::open(a[0]);
  const data::Manifest& m = ds.manifest();
  std::printf("dataset %s (%s)\n", ds.dir().c_str(),
              m.scanned ? "no manifest: scanned the HDF5 files" : "manifest dataset.json");
  if (!m.env.empty()) std::printf("env %s", m.env.c_str());
  if (!m.scanned) std::printf("  seed %llu", static_cast<unsigned long long>(m.seed));
  std::printf("\n");
  if (!m.knobs.empty()) {
    std::printf("knobs:");
    for (const auto& [k, v] : m.knobs) std::printf(" %s=%s", k.c_str(), v.c_str());
    std::printf("\n");
  }
  if (!m.generator.empty()) {
    std::printf("generator:");
    for (const auto& [k, v] : m.generator) std::printf(" %s=%s", k.c_str(), v.c_str());
    std::printf("\n");
  }
  std::printf("%-6s %6s %13s %10s %8s %8s\n", "split", "files", "trajectories", "frames", "mean T",
              "min T");
  for (const char* split : {"train", "test"}) {
    int files = 0;
    for (const auto& f : m.files) files += f.split == split;
    const auto ts = ds.trajectories(split);
    int64_t frames = 0, minT = ts.empty() ? 0 : INT64_MAX;
    for (const auto& t : ts) frames += t.T, minT = std::min(minT, t.T);
    std::printf("%-6s %6d %13zu %10lld %8.1f %8lld\n", split, files, ts.size(),
                static_cast<long long>(frames),
                ts.empty() ? 0.0 : static_cast<double>(frames) / static_cast<double>(ts.size()),
                static_cast<long long>(minT));
  }
  // Shapes and fields (from the first file), then per-trajectory small fields.
  const auto all = ds.trajectories();
  if (all.empty()) return 0;
  const data::TrajectoryFileReader first(ds.path_of(all.front()));
  const data::GroupInfo gi = first.inspect(all.front().group);
  std::printf("fields of %s/%s:\n", m.files[all.front().file].path.c_str(), gi.name.c_str());
  for (const auto& d : gi.datasets) {
    std::string dims = "(";
    for (size_t i = 0; i < d.dims.size(); ++i) {
      if (i) dims.push_back(',');
      dims.append(std::to_string(d.dims[i]));
    }
    dims.append(d.dims.size() == 1 ? ",)" : ")");
    std::printf("  %-11s %-20s %s\n", d.name.c_str(), dims.c_str(), d.dtype.c_str());
  }
  for (const auto& [k, v] : gi.attributes) std::printf("  @%-10s %s\n", k.c_str(), v.c_str());
  std::map<int64_t, int64_t> hist;
  std::vector<Stats> dims;
  Stats returns;
  int64_t successes = 0, with_success = 0, steps = 0;
  std::string file_path;
  std::unique_ptr<data::TrajectoryFileReader> reader;
  for (const auto& r : all) {
    if (ds.path_of(r) != file_path) {
      file_path = ds.path_of(r);
      reader = std::make_unique<data::TrajectoryFileReader>(file_path);
    }
    const data::Trajectory t =
        reader->read(r.group, data::kActions | data::kRewards | data::kEpReturns);
    if (!t.ta.empty()) {
      for (int64_t x : t.ta) hist[x]++;
    } else {
      dims.resize(static_cast<size_t>(t.action_dim));
      for (size_t i = 0; i < t.actions.size(); ++i) dims[i % dims.size()].add(t.actions[i]);
    }
    steps += t.T;
    returns.add(t.ep_returns.empty() ? 0 : t.ep_returns[0]);
    if (auto it = t.attributes.find("success"); it != t.attributes.end()) {
      ++with_success;
      successes += it->second == "1";
    }
  }
  if (!hist.empty()) {
    std::printf("action histogram (ta, all splits):\n");
    for (const auto& [act, n] : hist) {
      const char* name = act >= 0 && act < envs::kNumDiscreteActions
                             ? envs::kDirections[static_cast<size_t>(act)].name
                             : "?";
      std::printf("  %3lld %-10s %9lld  %5.1f%%\n", static_cast<long long>(act), name,
                  static_cast<long long>(n),
                  100.0 * static_cast<double>(n) / static_cast<double>(steps));
    }
  } else {
    std::printf("actions (continuous, dim %zu):\n", dims.size());
    for (size_t i = 0; i < dims.size(); ++i)
      std::printf("  dim %zu  mean %+.3f  std %.3f  min %+.3f  max %+.3f\n", i, dims[i].mean(),
                  dims[i].stdev(), dims[i].mn, dims[i].mx);
  }
  std::printf("episode returns: mean %.3f  std %.3f  min %.3f  max %.3f  (%d trajectories)\n",
              returns.mean(), returns.stdev(), returns.mn, returns.mx, static_cast<int>(returns.n));
  if (with_success > 0)
    std::printf("success: %.1f%% of %lld\n",
                100.0 * static_cast<double>(successes) / static_cast<double>(with_success),
                static_cast<long long>(with_success));
  if (m.has_return_levels) {
    std::printf("return levels (%d episodes): random %.3f  expert %.3f", m.return_episodes,
                m.random_return, m.expert_return);
    if (m.expert_return > m.random_return)
      std::printf("  -> normalised mean return of the data %.3f",
                  (returns.mean() - m.random_return) / (m.expert_return - m.random_return));
    std::printf("\n");
  }
  return 0;
}

}  // namespace

int cmd_dataset(const Args& args) {
  if (args.empty() || args[0] == "-h" || args[0] == "--help") {
    usage();
    return args.empty() ? 2 : 0;
  }
  const Args rest(args.begin() + 1, args.end());
  if (args[0] == "generate") return generate(rest);
  if (args[0] == "info") return info(rest);
  usage();
  throw std::invalid_argument("laof dataset: unknown subcommand '" + args[0] + "'");
}

}  // namespace laof::cli
