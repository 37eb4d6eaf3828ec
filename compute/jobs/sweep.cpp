#include "jobs/sweep.h"

#include <google/protobuf/text_format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "laof/run.pb.h"

namespace laof::jobs {
namespace fs = std::filesystem;
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

SweepRun read_run(const fs::path& dir, const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  proto::RunSummary s;
  if (!in || !google::protobuf::TextFormat::ParseFromString(text.str(), &s))
    throw std::runtime_error(file.string() + ": not a RunSummary (proto/laof/run.proto)");
  if (s.probe_size() == 0)
    throw std::runtime_error(file.string() + ": no probe point (probe.every and the final " +
                             "probe were off?)");
  const proto::TrainingJob& t = s.resolved_spec().training();
  const proto::ProbePoint& last = s.probe(s.probe_size() - 1);
  SweepRun r;
  r.dir = dir.string();
  r.method = t.model().method();
  r.action_ratio = t.action_ratio();
  r.seed = t.seed();
  r.steps = t.steps();
  r.probe_step = last.step();
  r.score = last.held_out();
  r.floor = s.has_floor() ? s.floor().held_out() : kNaN;
  r.chance = last.chance();
  r.discrete = s.discrete_actions();
  return r;
}

// mean and sample standard deviation of xs (NaNs left out); NaN mean for none.
std::pair<double, double> mean_std(const std::vector<double>& xs) {
  double sum = 0;
  int n = 0;
  for (double x : xs)
    if (!std::isnan(x)) sum += x, ++n;
  if (n == 0) return {kNaN, kNaN};
  const double mu = sum / n;
  double v = 0;
  for (double x : xs)
    if (!std::isnan(x)) v += (x - mu) * (x - mu);
  return {mu, n > 1 ? std::sqrt(v / (n - 1)) : 0.0};
}

// v with `digits` decimals, or as %g for digits < 0; "n/a" for NaN.
std::string fmt(int digits, double v) {
  if (std::isnan(v)) return "n/a";
  char b[64];
  if (digits < 0)
    std::snprintf(b, sizeof b, "%g", v);
  else
    std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

}  // namespace

RunFolder read_run_folder(const std::string& folder) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) throw std::runtime_error(folder + ": not a folder of runs");
  std::vector<fs::path> subs;
  for (const fs::directory_entry& e : fs::directory_iterator(folder))
    if (e.is_directory()) subs.push_back(e.path());
  std::sort(subs.begin(), subs.end());
  RunFolder out;
  for (const fs::path& d : subs) {
    const fs::path file = d / "summary.textproto";
    if (fs::exists(file))
      out.runs.push_back(read_run(d, file));
    else if (fs::exists(d / "spec.textproto"))  // a run that started (data folders are not runs)
      out.unfinished.push_back(d.string());
  }
  if (out.runs.empty() && out.unfinished.empty())
    throw std::runtime_error(folder + ": no runs (no sub-folder with summary.textproto)");
  return out;
}

SweepPoint parse_sweep_point(const std::string& arg) {
  const size_t eq = arg.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == arg.size())
    throw std::invalid_argument("sweep point '" + arg + "' is not X=FOLDER");
  SweepPoint p;
  size_t used = 0;
  try {
    p.x = std::stod(arg.substr(0, eq), &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != eq || !std::isfinite(p.x))
    throw std::invalid_argument("sweep point '" + arg + "': '" + arg.substr(0, eq) +
                                "' is not a number");
  p.folder = arg.substr(eq + 1);
  return p;
}

Sweep read_sweep(const std::vector<SweepPoint>& points) {
  Sweep s;
  std::set<double> xs;
  // (method, ratio) -> x -> runs
  std::map<std::pair<std::string, double>, std::map<double, std::vector<SweepRun>>> groups;
  std::set<int64_t> schedules;
  bool have_kind = false;
  for (const SweepPoint& p : points) {
    if (!xs.insert(p.x).second)
      throw std::invalid_argument("sweep point x = " + fmt(-1, p.x) + " given twice");
    RunFolder f = read_run_folder(p.folder);
    s.unfinished.insert(s.unfinished.end(), f.unfinished.begin(), f.unfinished.end());
    for (SweepRun& r : f.runs) {
      if (have_kind && r.discrete != s.discrete)
        throw std::runtime_error(r.dir + ": continuous and discrete actions in one sweep");
      s.discrete = r.discrete;
      have_kind = true;
      schedules.insert(r.steps);
      groups[{r.method, r.action_ratio}][p.x].push_back(std::move(r));
    }
  }
  s.mixed_schedules = schedules.size() > 1;
  std::map<std::string, int> ratios_per_method;
  for (const auto& [key, by_x] : groups) ++ratios_per_method[key.first];
  for (auto& [key, by_x] : groups) {
    const std::string label =
        ratios_per_method[key.first] > 1 ? key.first + " r=" + fmt(-1, key.second) : key.first;
    for (auto& [x, runs] : by_x) {
      SweepCell c;
      c.x = x;
      c.label = label;
      c.method = key.first;
      c.action_ratio = key.second;
      std::vector<double> scores, floors, chances;
      for (const SweepRun& r : runs) {
        scores.push_back(r.score);
        floors.push_back(r.floor);
        chances.push_back(r.chance);
      }
      std::tie(c.mean, c.std) = mean_std(scores);
      c.floor_mean = mean_std(floors).first;
      c.chance_mean = mean_std(chances).first;
      c.runs = std::move(runs);
      s.cells.push_back(std::move(c));
    }
  }
  std::stable_sort(s.cells.begin(), s.cells.end(), [](const SweepCell& a, const SweepCell& b) {
    return a.label != b.label ? a.label < b.label : a.x < b.x;
  });
  return s;
}

double sweep_floor_at(const Sweep& s, double x) {
  std::vector<double> floors;
  for (const SweepCell& c : s.cells)
    if (c.x == x)
      for (const SweepRun& r : c.runs) floors.push_back(r.floor);
  return mean_std(floors).first;
}

std::string sweep_table(const Sweep& s, const std::string& x_label) {
  const int pf = s.discrete ? 3 : 4;
  std::ostringstream o;
  o << "| " << x_label << " | method | runs | probe held-out " << (s.discrete ? "acc." : "MSE")
    << " (mean +- std) | per seed | floor | chance | probe step / schedule |\n"
    << "|---|---|---|---|---|---|---|---|\n";
  for (const SweepCell& c : s.cells) {
    std::string per, steps;
    std::set<std::string> sched;
    for (const SweepRun& r : c.runs) {
      per += (per.empty() ? "" : " / ") + fmt(pf, r.score) + " (s" + std::to_string(r.seed) + ")";
      sched.insert(std::to_string(r.probe_step) + " / " + std::to_string(r.steps));
    }
    for (const std::string& x : sched) steps += (steps.empty() ? "" : ", ") + x;
    o << "| " << fmt(-1, c.x) << " | " << c.label << (c.method == "supervised" ? " (ceiling)" : "")
      << " | " << c.runs.size() << " | " << fmt(pf, c.mean) << " +- " << fmt(pf, c.std) << " | "
      << per << " | " << fmt(pf, c.floor_mean) << " | "
      << (s.discrete ? fmt(3, c.chance_mean) : "-") << " | " << steps << " |\n";
  }
  if (s.mixed_schedules)
    o << "\nThe runs do not share one stage-1 schedule (last column): points with different "
         "schedules are not comparable.\n";
  if (!s.unfinished.empty()) {
    o << "\nUnfinished runs (no summary, left out):";
    for (const std::string& u : s.unfinished) o << " " << u;
    o << "\n";
  }
  return o.str();
}

}  // namespace laof::jobs
