#pragma once
// Line plots as PNG files for the demo's report (OpenCV drawing; no plotting library here).
// Axes span the data (y from 0 when every value is >= 0), widened to round tick values (see
// nice_axis), one colour per series with a legend, optional horizontal reference line (e.g.
// chance).
#include <string>
#include <vector>

namespace laof::cli {

struct Series {
  std::string name;
  std::vector<double> x, y;
};

struct PlotOptions {
  std::string title, xlabel, ylabel;
  int width = 720, height = 420;
  bool has_reference = false;
  double reference = 0.0;
  std::string reference_label;
  bool log_y = false;  // log10 of y (values <= 0 are skipped)
};

// An axis with round ticks that covers [lo, hi]: step = m * 10^k with m in {1, 2, 2.5, 5} the
// smallest such that at most max_ticks intervals span the range; from = floor(lo / step) * step,
// to = ceil(hi / step) * step. lo == hi gets a unit-wide range around it.
struct Axis {
  double from = 0, to = 1, step = 1;
};
Axis nice_axis(double lo, double hi, int max_ticks = 5);

// A tick's text: whole numbers below 10^6 without a fraction or exponent ("3000", "-25"),
// others with 3 significant digits ("0.25", "2.5"), an exponent below 0.01 and from 10^6 on
// ("5.0e-03", "1.2e+06"); zero is "0".
std::string tick_label(double v);

// Throws std::runtime_error naming the path when the PNG cannot be written.
void line_plot(const std::string& path, const std::vector<Series>& series, const PlotOptions& o);

// Reads the scalars `key` of a run's metrics.jsonl (io/run_log.h) as (step, value) pairs;
// `every` > 1 keeps the mean of each block of that many records (smoothing). Records without
// the key or with a null value are skipped, and so is a last line cut short (a killed run);
// any other line that is not JSON throws std::runtime_error naming the file and line.
Series read_metric(const std::string& jsonl, const std::string& key, const std::string& name,
                   int every = 1);

}  // namespace laof::cli
