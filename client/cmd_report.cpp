// `laof report sweep [--x-label L] [--title T] [--png FILE] [--md FILE] X=FOLDER ...`: the
// curve of issue 19 (LAPO, LAOF, floor and ceiling against distractor strength). Each X=FOLDER
// is one value of the knob and a folder of finished runs (deploy/experiments/reproduce.sh's
// --out); the runs are grouped by method and action ratio (jobs/sweep.h). Prints a markdown
// table (and writes it to --md), and with --png a line plot: one line per method (supervised =
// the ceiling), the floor (the random-init IDM) and, for discrete actions, chance.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "jobs/sweep.h"
#include "report_plot.h"

namespace laof::cli {
namespace {

int report_sweep(const Args& args) {
  std::string x_label = "moving distractors", title, png, md;
  std::vector<jobs::SweepPoint> points;
  for (size_t i = 0; i < args.size(); ++i) {
    auto value = [&]() -> const std::string& {
      if (i + 1 >= args.size()) throw std::invalid_argument(args[i] + " needs a value");
      return args[++i];
    };
    if (args[i] == "--x-label") {
      x_label = value();
    } else if (args[i] == "--title") {
      title = value();
    } else if (args[i] == "--png") {
      png = value();
    } else if (args[i] == "--md") {
      md = value();
    } else if (args[i].rfind("--", 0) == 0) {
      throw std::invalid_argument("laof report sweep: unexpected argument '" + args[i] + "'");
    } else {
      points.push_back(jobs::parse_sweep_point(args[i]));
    }
  }
  if (points.empty())
    throw std::invalid_argument(
        "usage: laof report sweep [--x-label L] [--title T] [--png FILE] [--md FILE] "
        "X=FOLDER ...");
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

}  // namespace

int cmd_report(const Args& args) {
  if (!args.empty() && args[0] == "sweep") return report_sweep(Args(args.begin() + 1, args.end()));
  throw std::invalid_argument(
      "usage: laof report sweep [--x-label L] [--title T] [--png FILE] [--md FILE] X=FOLDER ...");
}

}  // namespace laof::cli
