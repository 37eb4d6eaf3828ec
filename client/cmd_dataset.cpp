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
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "data/action_count.h"
#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "data/visibility.h"
#include "envs/generate.h"
#include "envs/knobs.h"
#include "envs/tasks.h"
#include "options.h"

namespace laof::cli {
namespace {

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

int generate(const envs::GenerateOptions& o) {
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

struct InfoOptions {
  std::string dir;
  int64_t vis_traj = 200;
};

int info(const InfoOptions& opts) {
  const std::string& dir = opts.dir;
  const int64_t vis_traj = opts.vis_traj;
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

struct SplitOptions {
  std::string target;
  double fraction = -1;
  uint64_t seed = 0;
  bool overwrite = false;
};

int split(const SplitOptions& opts) {
  namespace fs = std::filesystem;
  const std::string& target = opts.target;
  const double fraction = opts.fraction;
  const uint64_t seed = opts.seed;
  const bool overwrite = opts.overwrite;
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

// --NAME for an option named with dashes, plus --NAME_WITH_UNDERSCORES as the knobs are
// spelled (`dataset generate` has always read both).
std::string both_spellings(const std::string& dashed) {
  std::string under = dashed;
  std::replace(under.begin(), under.end(), '-', '_');
  return "--" + dashed + (under == dashed ? "" : ",--" + under);
}

void add_generate(CLI::App& dataset, Command& run) {
  auto o = std::make_shared<envs::GenerateOptions>();
  CLI::App& g = *dataset.add_subcommand(
      "generate", "generate a synthetic dataset of a task (expert episodes, HDF5, paper layout)");
  std::string tasks = "tasks:";
  for (const auto& t : envs::all_tasks()) tasks += " " + t.name;
  g.footer(tasks);
  auto opt = [&g](const std::string& name, auto& var, const std::string& help) {
    return g.add_option(both_spellings(name), var, help);
  };
  opt("env", o->env, "the task")->type_name("TASK")->required()->check(known_task());
  opt("episodes", o->episodes, "episodes")
      ->type_name("N")
      ->required()
      ->check(CLI::Range(1, 100000000));
  opt("seed", o->seed, "seed of the episodes")->type_name("S")->required()->check(at_least(0));
  opt("out", o->out_dir, "output directory")->type_name("DIR")->required();
  opt("test-fraction", o->test_fraction, "fraction of episodes in the test split")->type_name("F");
  opt("epsilon", o->epsilon, "the expert's random-action probability")->type_name("E");
  opt("sticky-p", o->sticky_p,
      "at each step not holding one, with probability P switch to a uniformly random action "
      "held for a geometric number of steps (0: off), then the expert resumes")
      ->type_name("P");
  opt("sticky-mean", o->sticky_mean, "mean steps a sticky random action is held (>= 1)")
      ->type_name("M");
  opt("threads", o->threads, "episodes generated in parallel (same result)")
      ->type_name("N")
      ->check(CLI::Range(1, 256));
  opt("episodes-per-file", o->episodes_per_file, "trajectories per HDF5 file")
      ->type_name("K")
      ->check(CLI::Range(1, 1000000));
  opt("levels", o->level_episodes, "episodes to measure random/expert returns (0: off)")
      ->type_name("M")
      ->check(CLI::Range(0, 100000));
  opt("min-return", o->min_return,
      "keep only episodes with return >= R (as the paper's filter; default: all)")
      ->type_name("R")
      ->default_str("");
  opt("gzip", o->gzip_level, "gzip level")->type_name("L")->check(CLI::Range(0, 9));
  g.add_flag_callback(
      "--no-gt,--no_gt", [o] { o->ground_truth = false; }, "do not write gt_mask / gt_flow");
  g.add_flag(both_spellings("store-render"), o->store_render,
             "also write the render-size frames (obs_render)");
  g.add_flag("--overwrite", o->overwrite, "replace a dataset already in DIR");
  add_knob_options(g, o->knobs);
  g.callback([&run, o] { run = [o] { return generate(*o); }; });
}

void add_info(CLI::App& dataset, Command& run) {
  auto o = std::make_shared<InfoOptions>();
  CLI::App& i = *dataset.add_subcommand("info", "what a dataset holds");
  i.footer(
      "Splits, fields, the action count (the dataset's num_actions, the task's, else the\n"
      "largest label + 1) and histogram (names only for this project's tasks), returns, and\n"
      "the action visibility, where the data has the ground truth (gt_mask, gt_flow): the\n"
      "fraction of windows (o_t, o_t+1) in which some stored pixel of the agent in o_t\n"
      "(gt_mask) with a non-zero ground-truth flow (gt_flow: the rendered agent moved) has\n"
      "another colour in o_t+1, i.e. the agent's motion changes a pixel it covers; a move\n"
      "hidden by rounding or area averaging is not visible, nor is any window where the\n"
      "agent does not move, whatever else changes (compute/data/visibility.h).");
  i.add_option("DIR", o->dir, "the dataset")->required();
  i.add_option("--visibility-trajectories", o->vis_traj,
               "the action visibility over the first N trajectories in manifest order (0: all)")
      ->type_name("N")
      ->check(at_least(0));
  i.callback([&run, o] { run = [o] { return info(*o); }; });
}

void add_split(CLI::App& dataset, Command& run) {
  auto o = std::make_shared<SplitOptions>();
  CLI::App& sp = *dataset.add_subcommand(
      "split", "a train / test split by trajectory for a dataset without one");
  sp.footer(
      "Writes DIR/dataset.json (for FILE: in its directory, listing that file only) with\n"
      "round(F * trajectories) whole trajectories (at least 1) in the test split, chosen by a\n"
      "seeded hash; deterministic, no trajectory on both sides, no data copied. The same split\n"
      "as the job spec's data.test_fraction / data.split_seed. An existing manifest with a test\n"
      "split is replaced only with --overwrite.");
  sp.add_option("DIR|FILE", o->target, "the dataset, or one file")->required();
  sp.add_option("--test-fraction", o->fraction, "fraction of trajectories in the test split")
      ->type_name("F")
      ->required()
      ->check(CLI::Validator(
          [](std::string& v) {
            double f = 0;
            const bool ok = CLI::detail::lexical_cast(v, f) && f > 0 && f < 1;
            return ok ? std::string() : "'" + v + "' is not in (0, 1)";
          },
          "(0, 1)"));
  sp.add_option("--seed", o->seed, "seed of the split")->type_name("S")->check(at_least(0));
  sp.add_flag("--overwrite", o->overwrite, "replace an existing manifest's split");
  sp.callback([&run, o] { run = [o] { return split(*o); }; });
}

}  // namespace

void add_dataset(CLI::App& laof, Command& run) {
  CLI::App& dataset =
      *laof.add_subcommand("dataset", "synthetic datasets in the paper's HDF5 layout");
  subcommand_group(dataset, run);
  add_generate(dataset, run);
  add_info(dataset, run);
  add_split(dataset, run);
}

}  // namespace laof::cli
