#include "report_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "io/json.h"

namespace laof::cli {
namespace {

const cv::Scalar kColours[] = {{31, 119, 180},  {214, 39, 40}, {44, 160, 44},   {255, 127, 14},
                               {148, 103, 189}, {140, 86, 75}, {227, 119, 194}, {127, 127, 127}};

}  // namespace

std::string tick_label(double v) {
  char b[32];
  const double a = std::fabs(v);
  if (a < 1e-12)
    return "0";
  else if (a < 1e6 && std::fabs(v - std::round(v)) < 1e-9 * std::max(1.0, a))
    std::snprintf(b, sizeof b, "%.0f", v);
  else if (a >= 1e6 || a < 0.01)
    std::snprintf(b, sizeof b, "%.1e", v);
  else
    std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

Axis nice_axis(double lo, double hi, int max_ticks) {
  if (!(hi > lo)) lo -= 0.5, hi = lo + 1.0;
  const double raw = (hi - lo) / std::max(1, max_ticks);
  const double p10 = std::pow(10.0, std::floor(std::log10(raw)));
  Axis a;
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    a.step = m * p10;
    // A small tolerance so that a bound already on a tick is not pushed one step out.
    a.from = std::floor(lo / a.step + 1e-9) * a.step;
    a.to = std::ceil(hi / a.step - 1e-9) * a.step;
    if ((a.to - a.from) / a.step <= max_ticks + 1e-9) break;
  }
  return a;
}

void line_plot(const std::string& path, const std::vector<Series>& series, const PlotOptions& o) {
  const double inf = std::numeric_limits<double>::infinity();
  double x0 = inf, x1 = -inf, y0 = inf, y1 = -inf;
  auto ty = [&](double v) { return o.log_y ? std::log10(v) : v; };
  for (const Series& s : series)
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (o.log_y && !(s.y[i] > 0)) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, ty(s.y[i]));
      y1 = std::max(y1, ty(s.y[i]));
    }
  if (o.has_reference) {
    y0 = std::min(y0, ty(o.reference));
    y1 = std::max(y1, ty(o.reference));
  }
  if (!(x1 >= x0)) x0 = 0, x1 = 1;
  if (!(y1 >= y0)) y0 = 0, y1 = 1;
  if (!o.log_y && y0 >= 0) y0 = 0;
  const Axis ax = nice_axis(x0, x1, 5), ay = nice_axis(y0, y1, 5);
  x0 = ax.from, x1 = ax.to, y0 = ay.from, y1 = ay.to;
  cv::Mat img(o.height, o.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  // The legend's column is as wide as its longest label (a sample line, a gap, the text), up
  // to half the image.
  int legend_w =
      o.has_reference ? cv::getTextSize(o.reference_label, font, 0.42, 1, nullptr).width : 0;
  for (const Series& s : series)
    legend_w = std::max(legend_w, cv::getTextSize(s.name, font, 0.42, 1, nullptr).width);
  const int L = 70, R = std::clamp(legend_w + 46, 120, o.width / 2), T = 36, B = 50;
  const int W = o.width - L - R, H = o.height - T - B;
  auto px = [&](double x) { return L + static_cast<int>(std::lround((x - x0) / (x1 - x0) * W)); };
  auto py = [&](double y) {
    return T + H - static_cast<int>(std::lround((ty(y) - y0) / (y1 - y0) * H));
  };
  const cv::Scalar black(0, 0, 0), grey(200, 200, 200);
  const int nx = static_cast<int>(std::lround((x1 - x0) / ax.step));
  const int ny = static_cast<int>(std::lround((y1 - y0) / ay.step));
  for (int k = 0; k <= nx; ++k) {
    const double xv = x0 + ax.step * k;
    const int gx = px(xv);
    cv::line(img, {gx, T}, {gx, T + H}, grey, 1);
    cv::putText(img, tick_label(xv), {gx - 15, T + H + 18}, font, 0.4, black, 1, cv::LINE_AA);
  }
  for (int k = 0; k <= ny; ++k) {
    const double yv = y0 + ay.step * k;  // on the log axis: an exponent
    const int gy = T + H - static_cast<int>(std::lround((yv - y0) / (y1 - y0) * H));
    cv::line(img, {L, gy}, {L + W, gy}, grey, 1);
    cv::putText(img, tick_label(o.log_y ? std::pow(10.0, yv) : yv), {4, gy + 4}, font, 0.4, black,
                1, cv::LINE_AA);
  }
  cv::rectangle(img, {L, T}, {L + W, T + H}, black, 1);
  cv::putText(img, o.title, {L, 16}, font, 0.55, black, 1, cv::LINE_AA);
  cv::putText(img, o.xlabel, {L + W / 2 - 30, o.height - 12}, font, 0.45, black, 1, cv::LINE_AA);
  cv::putText(img, o.ylabel, {4, T - 14}, font, 0.4, black, 1, cv::LINE_AA);
  int legend_y = T + 14;
  if (o.has_reference) {
    const int ry = py(o.reference);
    for (int x = L; x < L + W; x += 10) cv::line(img, {x, ry}, {x + 5, ry}, black, 1);
    for (int x = L + W + 10; x < L + W + 30; x += 10)
      cv::line(img, {x, legend_y - 4}, {x + 5, legend_y - 4}, black, 1);
    cv::putText(img, o.reference_label, {L + W + 34, legend_y}, font, 0.42, black, 1, cv::LINE_AA);
    legend_y += 18;
  }
  for (size_t si = 0; si < series.size(); ++si) {
    const Series& s = series[si];
    const cv::Scalar c = kColours[si % 8];
    const cv::Scalar bgr(c[2], c[1], c[0]);
    std::vector<cv::Point> pts;
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i)
      if (!o.log_y || s.y[i] > 0) pts.emplace_back(px(s.x[i]), py(s.y[i]));
    if (pts.size() > 1) cv::polylines(img, pts, false, bgr, 2, cv::LINE_AA);
    for (const cv::Point& p : pts)
      if (pts.size() < 40) cv::circle(img, p, 3, bgr, cv::FILLED, cv::LINE_AA);
    cv::line(img, {L + W + 10, legend_y - 4}, {L + W + 30, legend_y - 4}, bgr, 2);
    cv::putText(img, s.name, {L + W + 34, legend_y}, font, 0.42, black, 1, cv::LINE_AA);
    legend_y += 18;
  }
  cv::Mat bgr_img;
  cv::cvtColor(img, bgr_img, cv::COLOR_RGB2BGR);
  if (!cv::imwrite(path, bgr_img)) throw std::runtime_error(path + ": cannot write the PNG");
}

Series read_metric(const std::string& jsonl, const std::string& key, const std::string& name,
                   int every) {
  std::ifstream f(jsonl, std::ios::binary);
  if (!f) throw std::runtime_error(jsonl + ": cannot read");
  Series s;
  s.name = name;
  std::string line;
  double sx = 0, sy = 0;
  int n = 0;
  for (int64_t no = 1; std::getline(f, line); ++no) {
    io::Json rec;
    try {
      rec = io::parse_json(line, jsonl + ":" + std::to_string(no));
    } catch (const std::runtime_error&) {
      if (f.eof()) break;  // the last line of a killed run, cut short before its newline
      throw;
    }
    const io::Json* step = io::find_member(rec, "step");
    const io::Json* value = io::find_member(rec, key);
    if (step == nullptr || value == nullptr || !step->is_number() || !value->is_number()) continue;
    sx += step->get<double>();
    sy += value->get<double>();
    if (++n == std::max(1, every)) {
      s.x.push_back(sx / n);
      s.y.push_back(sy / n);
      sx = sy = 0;
      n = 0;
    }
  }
  return s;
}

}  // namespace laof::cli
