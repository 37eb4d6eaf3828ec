#pragma once
// Random and expert return levels, and the paper's normalised return
//   normalised = (R - random) / (expert - random).
//
// "random" is RandomPolicy, "expert" the scripted expert without exploration (epsilon 0),
// both as mean episode returns over fixed seeds (measure_return_levels). The reference table
// below was measured with this code at each task's default knobs (400 episodes, seed 2024):
//   fish 0.76 / 21.46, chase 1.68 / 22.84, leap 0 / 9.88, heist 0 / 9.98, reach 0.04 / 0.81
//   (random / expert mean return; reach: success rate, reward 1 on success);
// tests/envs re-measures a subset. A dataset generated with other knobs stores its own levels
// in its manifest (return_levels), measured the same way.
#include <cstdint>
#include <string>

#include "envs/knobs.h"

namespace laof::envs {

struct ReturnLevels {
  double random = 0, expert = 0;
  double random_success = 0, expert_success = 0;  // success rates (reach: the figure to use)
  int episodes = 0;
};

// Mean return of RandomPolicy(seed) and ExpertPolicy(0) over `episodes` episodes with seeds
// hash_u64(seed, i, "LEVELS") (i = 0..episodes-1), ground truth off, on `threads` threads
// (the result does not depend on threads).
ReturnLevels measure_return_levels(const std::string& task, const Knobs& knobs, int episodes,
                                   uint64_t seed, int threads = 1);

// The levels measured at default knobs (see above); throws std::invalid_argument for an
// unknown task.
ReturnLevels reference_return_levels(const std::string& task);

// (R - random) / (expert - random); throws std::invalid_argument if expert <= random.
double normalised_return(double R, const ReturnLevels& levels);

}  // namespace laof::envs
