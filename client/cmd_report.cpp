// `laof report sweep [--x-label L] [--title T] [--png FILE] [--md FILE] X=FOLDER ...`: the
// curve of issue 19 (LAPO, LAOF, floor and ceiling against distractor strength). Each X=FOLDER
// is one value of the knob and a folder of finished runs (deploy/experiments/reproduce.sh's
// --out); the runs are grouped by method and action ratio (jobs/sweep.h). Prints a markdown
// table (and writes it to --md), and with --png a line plot: one line per method (supervised =
// the ceiling), the floor (the random-init IDM) and, for discrete actions, chance.
// `laof report curves --key K --png FILE [--every N] [--reference V] NAME=RUN ...`: one scalar
// of runs' metrics.jsonl against the logged step (e.g. ppo/episode_return against environment
// steps), one line per run, each the mean of blocks of N records; --reference draws a
// horizontal line (e.g. the random policy's return).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "jobs/sweep.h"
#include "options.h"
#include "report_plot.h"

namespace laof::cli {
namespace {

struct SweepOptions {
  std::string x_label = "moving distractors", title, png, md;
  std::vector<std::string> points;  // X=FOLDER
};

int report_sweep(const SweepOptions& opts) {
  const std::string& x_label = opts.x_label;
  const std::string &title = opts.title, &png = opts.png, &md = opts.md;
  std::vector<jobs::SweepPoint> points;
  for (const std::string& p : opts.points) points.push_back(jobs::parse_sweep_point(p));
  const jobs::Sweep s = jobs::read_sweep(points);
  const std::string table = jobs::sweep_table(s, x_label);
  std::fputs(table.c_str(), stdout);
  if (!md.empty()) {
    std::ofstream f(md, std::ios::binary | std::ios::trunc);
    f << table;
    if (!f) throw std::runtime_error(md + ": cannot write the table");
  }
  if (png.empty()) return 0;
  std::map<std::string, Series> by_label;
  std::vector<std::string> order;
  for (const jobs::SweepCell& c : s.cells) {
    const std::string name = c.label + (c.method == "supervised" ? " (ceiling)" : "");
    if (!by_label.count(name)) order.push_back(name);
    Series& line = by_label[name];
    line.name = name;
    line.x.push_back(c.x);
    line.y.push_back(c.mean);
  }
  std::vector<Series> series;
  for (const std::string& n : order) series.push_back(by_label[n]);
  Series floor{"floor", {}, {}}, chance{"chance", {}, {}};
  std::map<double, std::vector<double>> chance_at;
  for (const jobs::SweepCell& c : s.cells) chance_at[c.x].push_back(c.chance_mean);
  for (const auto& [x, cs] : chance_at) {
    const double f = jobs::sweep_floor_at(s, x);
    if (!std::isnan(f)) floor.x.push_back(x), floor.y.push_back(f);
    double sum = 0;
    for (double v : cs) sum += v;
    chance.x.push_back(x);
    chance.y.push_back(sum / static_cast<double>(cs.size()));
  }
  if (!floor.x.empty()) series.push_back(floor);
  if (s.discrete) series.push_back(chance);
  PlotOptions po;
  po.title = title.empty() ? "held-out probe against " + x_label : title;
  po.xlabel = x_label;
  po.ylabel = s.discrete ? "probe accuracy" : "probe MSE";
  line_plot(png, series, po);
  std::printf("\nplot: %s\n", png.c_str());
  return 0;
}

struct CurvesOptions {
  std::string key, png, title, xlabel = "step", reference_label = "reference";
  int every = 1;
  double reference = std::nan("");
  std::vector<std::string> runs;  // NAME=RUN_DIR
};

int report_curves(const CurvesOptions& o) {
  std::vector<Series> series;
  for (const std::string& r : o.runs) {
    const size_t eq = r.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == r.size())
      throw std::invalid_argument("'" + r + "' is not NAME=RUN_DIR");
    const std::string name = r.substr(0, eq), dir = r.substr(eq + 1);
    Series s = read_metric(dir + "/metrics.jsonl", o.key, name, o.every);
    if (s.x.empty()) throw std::runtime_error(dir + "/metrics.jsonl: no " + o.key + " values");
    std::printf("%s: %zu points, last %g at %g\n", name.c_str(), s.x.size(), s.y.back(),
                s.x.back());
    series.push_back(std::move(s));
  }
  PlotOptions po;
  po.title = o.title.empty() ? o.key : o.title;
  po.xlabel = o.xlabel;
  po.ylabel = o.key;
  if (!std::isnan(o.reference)) {
    po.has_reference = true;
    po.reference = o.reference;
    po.reference_label = o.reference_label;
  }
  line_plot(o.png, series, po);
  std::printf("plot: %s\n", o.png.c_str());
  return 0;
}

}  // namespace

void add_report(CLI::App& laof, Command& run) {
  CLI::App& report = *laof.add_subcommand("report", "reports over finished runs");
  subcommand_group(report, run);
  auto o = std::make_shared<SweepOptions>();
  CLI::App& sweep = *report.add_subcommand(
      "sweep", "probe scores of finished runs against a knob: a markdown table, and a plot");
  sweep.add_option("X=FOLDER", o->points, "a knob value and a folder of finished runs")->required();
  sweep.add_option("--x-label", o->x_label, "the knob's name (the table's and plot's x axis)")
      ->type_name("L");
  sweep.add_option("--title", o->title, "plot title (default: held-out probe against L)")
      ->type_name("T");
  sweep.add_option("--png", o->png, "also write a line plot")->type_name("FILE");
  sweep.add_option("--md", o->md, "also write the table")->type_name("FILE");
  sweep.callback([&run, o] { run = [o] { return report_sweep(*o); }; });
  auto c = std::make_shared<CurvesOptions>();
  CLI::App& curves = *report.add_subcommand(
      "curves", "one logged scalar of several runs against the step: a line plot");
  curves.add_option("NAME=RUN", c->runs, "a line's name and a run directory")->required();
  curves.add_option("--key", c->key, "the scalar, e.g. ppo/episode_return")->required();
  curves.add_option("--png", c->png, "the plot to write")->type_name("FILE")->required();
  curves.add_option("--every", c->every, "mean of each block of N records")
      ->type_name("N")
      ->check(at_least(1));
  curves.add_option("--reference", c->reference, "a horizontal reference line")->type_name("V");
  curves.add_option("--reference-label", c->reference_label, "its legend")->type_name("L");
  curves.add_option("--x-label", c->xlabel, "the x axis (default: step)")->type_name("L");
  curves.add_option("--title", c->title, "plot title (default: the key)")->type_name("T");
  curves.callback([&run, c] { run = [c] { return report_curves(*c); }; });
}

}  // namespace laof::cli
