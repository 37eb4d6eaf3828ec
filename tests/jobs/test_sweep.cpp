// jobs/sweep.h: runs of several folders grouped into (x, method) cells with hand-computed
// means, sample standard deviations and floors; unfinished runs listed; bad input named.
#include <google/protobuf/text_format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "common/temp_dir.h"
#include "jobs/sweep.h"
#include "laof/run.pb.h"

namespace laof::jobs {
namespace {
namespace fs = std::filesystem;

class SweepTest : public ::testing::Test {
 protected:
  // A finished run: probe points at steps 1000 (score - 0.1) and `steps` (score).
  void run(const std::string& point, const std::string& name, const std::string& method,
           float ratio, uint64_t seed, double score, double floor, int64_t steps = 3000) {
    proto::RunSummary s;
    proto::TrainingJob* t = s.mutable_resolved_spec()->mutable_training();
    t->mutable_model()->set_method(method);
    t->set_action_ratio(ratio);
    t->set_seed(seed);
    t->set_steps(steps);
    s.set_discrete_actions(true);
    for (int64_t step : {int64_t{1000}, steps}) {
      proto::ProbePoint* p = s.add_probe();
      p->set_step(step);
      p->set_held_out(step == steps ? score : score - 0.1);
      p->set_chance(0.25);
    }
    s.mutable_floor()->set_held_out(floor);
    std::string text;
    google::protobuf::TextFormat::PrintToString(s, &text);
    write(point + "/" + name + "/summary.textproto", text);
  }
  void write(const std::string& rel, const std::string& text) {
    const fs::path p = root_ / rel;
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
  }
  std::string at(const std::string& rel) const { return (root_ / rel).string(); }

  test::TempDir tmp_{"laof_sweep_"};
  const fs::path& root_ = tmp_.path();
};

TEST_F(SweepTest, GroupsRunsByMethodAndPointWithMeanStdAndFloor) {
  run("d0", "lapo-r0.01-s1", "lapo", 0.01f, 1, 0.40, 0.20);
  run("d0", "lapo-r0.01-s2", "lapo", 0.01f, 2, 0.60, 0.30);
  run("d0", "laof-r0.01-s1", "laof", 0.01f, 1, 0.70, 0.20);
  run("d0", "supervised-r1-s1", "supervised", 1.f, 1, 0.95, 0.25);
  run("d8", "lapo-r0.01-s1", "lapo", 0.01f, 1, 0.10, 0.10);
  write("d8/fish32/info.txt", "a data folder, not a run\n");
  write("d8/laof-r0.01-s1/spec.textproto", "name: \"started, not finished\"\n");

  const Sweep s = read_sweep({{8, at("d8")}, {0, at("d0")}});
  ASSERT_EQ(s.cells.size(), 4u);  // laof@0, lapo@0, lapo@8, supervised@0 (label, then x)
  EXPECT_EQ(s.cells[0].label, "laof");
  EXPECT_EQ(s.cells[1].label, "lapo");
  EXPECT_EQ(s.cells[1].x, 0);
  EXPECT_EQ(s.cells[2].label, "lapo");
  EXPECT_EQ(s.cells[2].x, 8);
  EXPECT_EQ(s.cells[3].label, "supervised");
  EXPECT_NEAR(s.cells[1].mean, 0.5, 1e-12);            // (0.4 + 0.6) / 2, the last probe
  EXPECT_NEAR(s.cells[1].std, std::sqrt(0.02), 1e-9);  // sqrt((0.01 + 0.01) / (2 - 1))
  EXPECT_NEAR(s.cells[1].floor_mean, 0.25, 1e-12);
  EXPECT_EQ(s.cells[0].std, 0.0);  // one run
  EXPECT_NEAR(s.cells[2].mean, 0.1, 1e-12);
  EXPECT_NEAR(sweep_floor_at(s, 0), (0.2 + 0.3 + 0.2 + 0.25) / 4, 1e-12);
  EXPECT_NEAR(sweep_floor_at(s, 8), 0.1, 1e-12);
  EXPECT_FALSE(s.mixed_schedules);
  ASSERT_EQ(s.unfinished.size(), 1u);  // the started laof run; the data folder is no run
  EXPECT_NE(s.unfinished[0].find("laof-r0.01-s1"), std::string::npos);

  const std::string table = sweep_table(s, "distractors");
  EXPECT_NE(table.find("| 0 | lapo | 2 | 0.500 +- 0.141 | 0.400 (s1) / 0.600 (s2) | 0.250 |"),
            std::string::npos)
      << table;
  EXPECT_NE(table.find("supervised (ceiling)"), std::string::npos);
  EXPECT_NE(table.find("Unfinished runs"), std::string::npos);
}

TEST_F(SweepTest, SeveralRatiosOfOneMethodGetTheirOwnLinesAndSchedulesAreCompared) {
  run("a", "laof_action-r0.01-s1", "laof_action", 0.01f, 1, 0.3, 0.1);
  run("a", "laof_action-r0.1-s1", "laof_action", 0.1f, 1, 0.5, 0.1, 9000);
  const Sweep s = read_sweep({{1, at("a")}});
  ASSERT_EQ(s.cells.size(), 2u);
  EXPECT_EQ(s.cells[0].label, "laof_action r=0.01");
  EXPECT_EQ(s.cells[1].label, "laof_action r=0.1");
  EXPECT_EQ(s.cells[1].runs[0].probe_step, 9000);
  EXPECT_TRUE(s.mixed_schedules);
  EXPECT_NE(sweep_table(s, "x").find("not comparable"), std::string::npos);
}

TEST_F(SweepTest, BadInputIsNamed) {
  EXPECT_THROW(parse_sweep_point("runs/d0"), std::invalid_argument);
  EXPECT_THROW(parse_sweep_point("eight=runs/d8"), std::invalid_argument);
  EXPECT_THROW(parse_sweep_point("8="), std::invalid_argument);
  const SweepPoint p = parse_sweep_point("2.5=runs/a=b");
  EXPECT_EQ(p.x, 2.5);
  EXPECT_EQ(p.folder, "runs/a=b");

  auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { read_run_folder(at("missing")); }).find("missing: not a folder"),
            std::string::npos);
  fs::create_directories(root_ / "empty");
  EXPECT_NE(message([&] { read_run_folder(at("empty")); }).find("no runs"), std::string::npos);
  write("bad/lapo-r0.01-s1/summary.textproto", "probe { held_out: oops }\n");
  EXPECT_NE(message([&] {
              read_run_folder(at("bad"));
            }).find("lapo-r0.01-s1/summary.textproto: not a RunSummary"),
            std::string::npos);
  write("noprobe/lapo-r0.01-s1/summary.textproto", "method: \"lapo\"\n");
  EXPECT_NE(message([&] { read_run_folder(at("noprobe")); }).find("no probe point"),
            std::string::npos);
  run("x", "lapo-r0.01-s1", "lapo", 0.01f, 1, 0.4, 0.2);
  EXPECT_NE(message([&] {
              read_sweep({{0, at("x")}, {0, at("x")}});
            }).find("given twice"),
            std::string::npos);
}

}  // namespace
}  // namespace laof::jobs
