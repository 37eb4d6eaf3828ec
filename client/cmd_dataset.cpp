// `laof dataset generate ...`, `laof dataset info DIR` and `laof dataset split DIR|FILE`:
// synthetic datasets in the paper's HDF5 layout (compute/envs/generate.h), what a dataset
// holds (compute/data/dataset.h, action_count.h, visibility.h), and a train / test split by
// trajectory for a dataset without one (the authors' files).
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "data/action_count.h"
#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "data/visibility.h"
#include "envs/generate.h"
#include "envs/knobs.h"
#include "envs/tasks.h"

namespace laof::cli {
namespace {

void usage() {
  std::printf(
      "usage: laof dataset generate --env TASK --episodes N --seed S --out DIR [options]\n"
      "       laof dataset info DIR [--visibility-trajectories N]\n"
      "       laof dataset split DIR|FILE --test-fraction F [--seed S] [--overwrite]\n"
      "info: splits, fields, the action count (the dataset's num_actions, the task's, else the\n"
      "  largest label + 1) and histogram (names only for this project's tasks), returns, and\n"
      "  the action visibility, where the data has the ground truth (gt_mask, gt_flow): the\n"
      "  fraction of windows (o_t, o_t+1) in which some stored pixel of the agent in o_t\n"
      "  (gt_mask) with a non-zero ground-truth flow (gt_flow: the rendered agent moved) has\n"
      "  another colour in o_t+1, i.e. the agent's motion changes a pixel it covers; a move\n"
      "  hidden by rounding or area averaging is not visible, nor is any window where the\n"
      "  agent does not move, whatever else changes (compute/data/visibility.h).\n"
      "  Over the first N trajectories in manifest order (default 200, 0: all).\n"
      "split: writes DIR/dataset.json (for FILE: in its directory, listing that file only)\n"
      "  with round(F * trajectories) whole trajectories (at least 1) in the test split, chosen\n"
      "  by a seeded hash (default seed 0); deterministic, no trajectory on both sides, no data\n"
      "  copied. The same split as the job spec's data.test_fraction / data.split_seed. An\n"
      "  existing manifest with a test split is replaced only with --overwrite.\n"
      "generate options:\n"
      "  --test-fraction F      fraction of episodes in the test split (default 0.1)\n"
      "  --epsilon E            the expert's random-action probability (default 0.1)\n"
      "  --sticky-p P           at each step not holding one, with probability P switch to a\n"
      "                         uniformly random action held for a geometric number of steps\n"
      "                         (default 0: off), then the expert resumes\n"
      "  --sticky-mean M        mean steps a sticky random action is held (default 8, >= 1)\n"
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
    } else if (name == "sticky_p") {
      o.sticky_p = to_double(opt, need_value(a, i));
    } else if (name == "sticky_mean") {
      o.sticky_mean = to_double(opt, need_value(a, i));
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

// Prints the action visibility (data/visibility.h) over the first `max_traj` trajectories.
void print_visibility(const data::Dataset& ds, const std::vector<data::TrajectoryRef>& all,
                      int64_t max_traj, bool named) {
  const size_t n = max_traj > 0 ? std::min(all.size(), static_cast<size_t>(max_traj)) : all.size();
  data::Visibility v;
  std::string file_path;
  std::unique_ptr<data::TrajectoryFileReader> reader;
  for (size_t i = 0; i < n; ++i) {
    const data::TrajectoryRef& r = all[i];
    if (ds.path_of(r) != file_path) {
      file_path = ds.path_of(r);
      reader = std::make_unique<data::TrajectoryFileReader>(file_path);
    }
    const data::GroupInfo gi = reader->inspect(r.group);
    if (!gi.has("gt_mask") || !gi.has("gt_flow")) {
      std::printf("action visibility: n/a (%s group '%s' has no gt_mask / gt_flow)\n",
                  file_path.c_str(), r.group.c_str());
      return;
    }
    const data::Trajectory t = reader->read(
        r.group, data::kObs | data::kDone | data::kActions | data::kGtMask | data::kGtFlow);
    v.add(data::action_visibility(t, file_path + ": group '" + r.group + "'"));
  }
  auto frac = [](int64_t a, int64_t b) { return b ? static_cast<double>(a) / b : 0.0; };
  std::printf(
      "action visibility %.3f: the agent's motion changes a stored pixel it covers in %lld of "
      "%lld windows (%zu of %zu trajectories); its ground-truth flow is non-zero in %.3f, of "
      "those visible %.3f\n",
      v.fraction(), static_cast<long long>(v.visible), static_cast<long long>(v.windows), n,
      all.size(), frac(v.moving, v.windows), frac(v.visible, v.moving));
  if (!v.windows_by_action.empty()) {
    std::printf("  visible per action:");
    for (size_t k = 0; k < v.windows_by_action.size(); ++k) {
      if (v.windows_by_action[k] == 0) continue;
      if (named && k < envs::kDirections.size())
        std::printf(" %s %.2f", envs::kDirections[k].name,
                    frac(v.visible_by_action[k], v.windows_by_action[k]));
      else
        std::printf(" %zu:%.2f", k, frac(v.visible_by_action[k], v.windows_by_action[k]));
    }
    std::printf("\n");
  }
}

int info(const Args& a) {
  std::string dir;
  int64_t vis_traj = 200;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i] == "--visibility-trajectories") {
      vis_traj = to_int(a[i], need_value(a, i));
      if (vis_traj < 0) throw std::invalid_argument("--visibility-trajectories must be >= 0");
    } else if (a[i].rfind("--", 0) == 0 || !dir.empty()) {
      throw std::invalid_argument("usage: laof dataset info DIR [--visibility-trajectories N]");
    } else {
      dir = a[i];
    }
  }
  if (dir.empty())
    throw std::invalid_argument("usage: laof dataset info DIR [--visibility-trajectories N]");
  const data::Dataset ds = data::Dataset::open(dir);
  const data::Manifest& m = ds.manifest();
  std::printf("dataset %s (%s)\n", ds.dir().c_str(),
              m.scanned ? "no manifest: scanned the HDF5 files" : "manifest dataset.json");
  if (!m.env.empty()) std::printf("env %s%s", m.env.c_str(), m.scanned ? "\n" : "  ");
  if (!m.scanned) std::printf("seed %llu\n", static_cast<unsigned long long>(m.seed));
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
    std::vector<std::string> paths;  // a file split by trajectory is listed once per split
    for (const auto& f : m.files)
      if (f.split == split && std::find(paths.begin(), paths.end(), f.path) == paths.end())
        paths.push_back(f.path);
    const auto ts = ds.trajectories(split);
    int64_t frames = 0, minT = ts.empty() ? 0 : INT64_MAX;
    for (const auto& t : ts) frames += t.T, minT = std::min(minT, t.T);
    std::printf("%-6s %6zu %13zu %10lld %8.1f %8lld\n", split, paths.size(), ts.size(),
                static_cast<long long>(frames),
                ts.empty() ? 0.0 : static_cast<double>(frames) / static_cast<double>(ts.size()),
                static_cast<long long>(minT));
  }
  if (ds.trajectories("test").empty())
    std::printf(
        "no test split: `laof dataset split %s --test-fraction F` (or the job spec's "
        "data.test_fraction) splits it by trajectory\n",
        ds.dir().c_str());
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
  const int task_actions = envs::task_discrete_actions(m.env);
  if (!hist.empty()) {
    const data::ActionCount count =
        data::resolve_action_count(0, m, task_actions, std::max<int64_t>(0, hist.rbegin()->first));
    const bool named = task_actions > 0;
    std::printf("actions: %d discrete (%s)%s\n", count.count, count.source.c_str(),
                named ? "" : "; not one of this project's tasks: ids only, no names");
    int64_t outside = 0, top_n = 0, top = 0;
    for (const auto& [act, n] : hist) {
      if (act < 0 || act >= count.count) outside += n;
      if (n > top_n) top_n = n, top = act;
    }
    std::printf("action histogram (ta, all splits, share of steps):\n");
    for (const auto& [act, n] : hist) {
      const char* name = named && act >= 0 && act < envs::kNumDiscreteActions
                             ? envs::kDirections[static_cast<size_t>(act)].name
                             : "";
      std::printf("  %3lld %-10s %9lld  %5.1f%%\n", static_cast<long long>(act), name,
                  static_cast<long long>(n),
                  100.0 * static_cast<double>(n) / static_cast<double>(steps));
    }
    for (int64_t k = 0; k < count.count; ++k)
      if (!hist.count(k)) std::printf("  %3lld (never taken)\n", static_cast<long long>(k));
    std::printf("most common action %lld: %.1f%% of steps\n", static_cast<long long>(top),
                100.0 * static_cast<double>(top_n) / static_cast<double>(steps));
    if (outside > 0)
      std::printf(
          "warning: %lld steps have labels outside 0..%d; training stops on them "
          "(set model.num_actions)\n",
          static_cast<long long>(outside), count.count - 1);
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
  print_visibility(ds, all, vis_traj, task_actions > 0);
  return 0;
}

int split(const Args& a) {
  namespace fs = std::filesystem;
  std::string target;
  double fraction = -1;
  uint64_t seed = 0;
  bool overwrite = false;
  for (size_t i = 0; i < a.size(); ++i) {
    const std::string& opt = a[i];
    if (opt == "--test-fraction") {
      fraction = to_double(opt, need_value(a, i));
    } else if (opt == "--seed") {
      const long long v = to_int(opt, need_value(a, i));
      if (v < 0) throw std::invalid_argument("--seed must be >= 0");
      seed = static_cast<uint64_t>(v);
    } else if (opt == "--overwrite") {
      overwrite = true;
    } else if (opt.rfind("--", 0) == 0 || !target.empty()) {
      throw std::invalid_argument("laof dataset split: unexpected '" + opt +
                                  "' (laof dataset --help)");
    } else {
      target = opt;
    }
  }
  if (target.empty() || fraction < 0)
    throw std::invalid_argument(
        "usage: laof dataset split DIR|FILE --test-fraction F [--seed S] [--overwrite]");
  if (!(fraction > 0 && fraction < 1))
    throw std::invalid_argument("--test-fraction must be in (0, 1)");
  std::error_code ec;
  const bool is_file = fs::is_regular_file(target, ec);
  const std::string dir = is_file ? fs::absolute(target).parent_path().string() : target;
  const fs::path manifest_path = fs::path(dir) / data::kManifestName;
  const bool had_manifest = fs::exists(manifest_path, ec);
  data::Manifest m;
  if (is_file) {
    if (had_manifest && !overwrite)
      throw std::runtime_error(manifest_path.string() +
                               " exists; --overwrite replaces it by one listing only " +
                               fs::path(target).filename().string());
    m = data::scan_files(dir, {fs::path(target).filename().string()});
  } else {
    const data::Dataset ds = data::Dataset::open(dir);
    const size_t have = ds.trajectories("test").size();
    if (had_manifest && have > 0 && !overwrite)
      throw std::runtime_error(manifest_path.string() + " already has a test split (" +
                               std::to_string(have) +
                               " trajectories); --overwrite re-splits every trajectory");
    if (!had_manifest && have > 0)
      std::printf(
          "note: %zu trajectories of files named *test* were in the test split by "
          "name; the split below pools every trajectory\n",
          have);
    m = ds.manifest();
  }
  data::Manifest out;
  try {
    out = data::split_by_trajectory(m, fraction, seed);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(target + ": " + e.what());
  }
  out.generator["split"] = "laof dataset split, by trajectory";
  out.generator["split_test_fraction"] = std::to_string(fraction);
  out.generator["split_seed"] = std::to_string(seed);
  data::write_manifest(dir, out);
  const data::Dataset check = data::Dataset::open(dir);  // reads it back as training will
  std::printf(
      "wrote %s: train %zu trajectories (%lld frames), test %zu trajectories (%lld "
      "frames), test fraction %g, seed %llu\n",
      manifest_path.string().c_str(), check.trajectories("train").size(),
      static_cast<long long>(check.frames("train")), check.trajectories("test").size(),
      static_cast<long long>(check.frames("test")), fraction,
      static_cast<unsigned long long>(seed));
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
  if (args[0] == "split") return split(rest);
  usage();
  throw std::invalid_argument("laof dataset: unknown subcommand '" + args[0] + "'");
}

}  // namespace laof::cli
