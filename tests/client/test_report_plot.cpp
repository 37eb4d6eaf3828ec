// report_plot.h: round axis ticks on hand-worked ranges, a plot that is written, and the
// metrics.jsonl reader (what a RunLog writes, smoothed; a corrupt line named).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "io/run_log.h"
#include "report_plot.h"

namespace laof::cli {
namespace {

void expect_axis(double lo, double hi, double from, double to, double step) {
  const Axis a = nice_axis(lo, hi, 5);
  EXPECT_NEAR(a.from, from, 1e-12) << lo << ".." << hi;
  EXPECT_NEAR(a.to, to, 1e-12) << lo << ".." << hi;
  EXPECT_NEAR(a.step, step, 1e-12) << lo << ".." << hi;
}

TEST(NiceAxis, RoundTicksThatCoverTheData) {
  expect_axis(0, 0.967, 0, 1.0, 0.2);      // was ticks 0, 0.254, 0.508, ...
  expect_axis(0, 8, 0, 8, 2);              // 8 / 5 = 1.6 -> 2: four intervals
  expect_axis(0, 3000, 0, 3000, 1000);     // 600 -> 1000 (2.5 would give 625-wide ticks: no)
  expect_axis(0.118, 0.772, 0, 0.8, 0.2);  // 0.654 / 5 = 0.13 -> 0.2
  expect_axis(0.2, 0.3, 0.2, 0.3, 0.02);   // 0.02 -> 1 x 10^-2 is too fine (10), 2 x: 5
  expect_axis(-3.2, -1.1, -3.5, -1, 0.5);  // exponents of a log axis (0.2, 0.25: 11, 9)
  expect_axis(5, 5, 4.5, 5.5, 0.25);       // one value: a unit range (0.2 gives 6)
}

TEST(NiceAxis, NeverMoreThanTheTicksAsked) {
  for (double hi : {0.001, 0.37, 1.0, 7.3, 12.0, 99.0, 438.0, 812.0, 12345.0}) {
    const Axis a = nice_axis(0, hi, 5);
    EXPECT_LE((a.to - a.from) / a.step, 5 + 1e-9) << hi;
    EXPECT_LE(a.from, 0);
    EXPECT_GE(a.to, hi);
  }
}

TEST(TickLabel, WholeNumbersWithoutExponentsOthersWithThreeDigits) {
  EXPECT_EQ(tick_label(0), "0");
  EXPECT_EQ(tick_label(1e-17), "0");    // 0.1 + 0.2 - 0.3: a tick meant to be 0
  EXPECT_EQ(tick_label(1000), "1000");  // was "1.0e+03"
  EXPECT_EQ(tick_label(25000), "25000");
  EXPECT_EQ(tick_label(-3), "-3");
  EXPECT_EQ(tick_label(0.6000000000000001), "0.6");  // 3 x 0.2
  EXPECT_EQ(tick_label(2.5), "2.5");
  EXPECT_EQ(tick_label(0.25), "0.25");
  EXPECT_EQ(tick_label(0.005), "5.0e-03");
  EXPECT_EQ(tick_label(2e6), "2.0e+06");
}

TEST(LinePlot, WritesAPngAndNamesAPathItCannotWrite) {
  const std::string png = (std::filesystem::temp_directory_path() /
                           ("laof_plot_" + std::to_string(::getpid()) + ".png"))
                              .string();
  PlotOptions o;
  o.title = "t";
  line_plot(png, {{"a", {0, 1, 2}, {0.1, 0.5, 0.4}}, {"b", {0, 2}, {0.3, 0.9}}}, o);
  EXPECT_GT(std::filesystem::file_size(png), 1000u);
  std::filesystem::remove(png);
  EXPECT_THROW(line_plot("/nonexistent-dir/x.png", {{"a", {0, 1}, {0, 1}}}, o), std::runtime_error);
}

TEST(ReadMetric, ReadsWhatARunLogWroteAndNamesACorruptLine) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("laof_metric_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::string jsonl;
  {
    io::RunLog log(dir.string());
    log.log(0, {{"loss", 4.0}, {"lr", 0.1}});
    log.log(10, {{"lr", 0.1}});  // no loss: skipped
    log.log(20, {{"loss", 2.0}});
    log.log(30, {{"loss", std::nan("")}});  // null: skipped
    log.log(40, {{"loss", 1.0}});
    jsonl = log.jsonl_path();
  }
  const Series s = read_metric(jsonl, "loss", "train", 1);
  EXPECT_EQ(s.name, "train");
  EXPECT_EQ(s.x, (std::vector<double>{0, 20, 40}));
  EXPECT_EQ(s.y, (std::vector<double>{4, 2, 1}));
  const Series m = read_metric(jsonl, "loss", "smooth", 2);  // the mean of each pair
  EXPECT_EQ(m.x, (std::vector<double>{10}));
  EXPECT_EQ(m.y, (std::vector<double>{3}));
  // A last line cut short (a killed run) is left out; a corrupt line before it is an error.
  std::ofstream(jsonl, std::ios::app) << "{\"step\":50,\"loss\":0.";
  EXPECT_EQ(read_metric(jsonl, "loss", "cut").y.size(), 3u);
  std::ofstream(jsonl, std::ios::app) << "\n{\"step\":60,\"loss\":0.5}\n";
  try {
    read_metric(jsonl, "loss", "bad");
    ADD_FAILURE() << "read a corrupt line";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(jsonl + ":6: invalid JSON", 0), 0u) << e.what();
  }
  std::filesystem::remove_all(dir);
  EXPECT_THROW(read_metric(jsonl, "loss", "gone"), std::runtime_error);
}

}  // namespace
}  // namespace laof::cli
