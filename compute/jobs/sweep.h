#pragma once
// A sweep of finished runs against one knob (issue 19: LAPO, LAOF, floor and ceiling against
// distractor strength). A point is a value x of the knob and a folder of runs laid out as
// deploy/experiments/reproduce.sh writes them: FOLDER/<run>/summary.textproto (RunSummary,
// proto/laof/run.proto). A sub-folder without a summary is an unfinished run: listed, not used.
//
// Runs are grouped by (method, action ratio) into cells, one cell per (x, group). A run's score
// is its last probe point's held-out value (accuracy, or MSE for continuous actions), its floor
// the step-0 probe of its random-init IDM. Over a cell's n runs:
//   mean = (1/n) sum_i s_i,   std = sqrt(sum_i (s_i - mean)^2 / (n - 1))   (0 when n = 1)
// The ceiling is the group of method "supervised" (the IDM trained on every true action).
#include <cstdint>
#include <string>
#include <vector>

namespace laof::jobs {

struct SweepRun {
  std::string dir;          // the run's folder
  std::string method;       // model.method of the resolved spec
  double action_ratio = 0;  // resolved training.action_ratio
  uint64_t seed = 0;
  int64_t steps = 0;       // stage-1 schedule length (resolved training.steps)
  int64_t probe_step = 0;  // the step of the last probe point
  double score = 0;        // last probe point: held_out
  double floor = 0;        // floor.held_out (NaN if the run has no floor)
  double chance = 0;       // last probe point: chance (discrete actions)
  bool discrete = true;
};

struct RunFolder {
  std::vector<SweepRun> runs;           // ordered by folder name
  std::vector<std::string> unfinished;  // sub-folders without summary.textproto
};

// Every run under `folder`. Throws std::runtime_error naming the folder when it does not exist
// or holds no run at all, and naming the file when a summary does not parse or has no probe.
RunFolder read_run_folder(const std::string& folder);

struct SweepPoint {
  double x = 0;
  std::string folder;
};
// "X=FOLDER" (X a number). Throws std::invalid_argument naming the argument.
SweepPoint parse_sweep_point(const std::string& arg);

struct SweepCell {
  double x = 0;
  std::string label;  // "lapo" or, where a method appears with several ratios, "lapo r=0.05"
  std::string method;
  double action_ratio = 0;
  std::vector<SweepRun> runs;
  double mean = 0, std = 0;
  double floor_mean = 0;  // over the runs that have a floor (NaN if none)
  double chance_mean = 0;
};

struct Sweep {
  std::vector<SweepCell> cells;  // ordered by label, then x
  std::vector<std::string> unfinished;
  bool discrete = true;
  bool mixed_schedules = false;  // the runs do not all have the same stage-1 steps
};

// Reads every point's folder and groups its runs. Throws (see read_run_folder), also when two
// points have the same x, or the runs mix discrete and continuous actions.
Sweep read_sweep(const std::vector<SweepPoint>& points);

// The floor at x: the mean of the floors of every run at x (every method shares the IDM
// architecture and the scored windows). NaN when no run at x has a floor.
double sweep_floor_at(const Sweep& s, double x);

// A markdown table: x, label, runs, mean +- std, per seed, floor, chance, probe step; then the
// schedules and the unfinished runs.
std::string sweep_table(const Sweep& s, const std::string& x_label);

}  // namespace laof::jobs
