#pragma once
// What follows the parameters in a PPO assignment's tensor (params | inputs), one block per
// task in the assignment's task order:
//   ppo_rollout  [group, iteration, then per copy of the group: episode, n, n actions]
//   ppo_shard    the micro-shard's jobs::PpoSlice (flat, PpoSlice::flat_size floats)
//   ppo_eval     nothing
// Integers travel as floats, exact below 2^24; encoding a larger one throws, and decoding
// checks that every value is a whole number in range, naming the task and the field.
#include <cstdint>
#include <vector>

#include "jobs/ppo.h"

namespace laof::service {

inline constexpr int64_t kMaxExactFloatInt = int64_t{1} << 24;

void append_rollout_input(std::vector<float>& out, int group, int64_t iteration,
                          const std::vector<jobs::PpoCopy>& copies);

struct RolloutInput {
  int group = 0;
  int64_t iteration = 0;
  std::vector<jobs::PpoCopy> copies;
};
// Reads one block at p (advancing it), without reading past `end`; the group's copy count and
// the action count come from the model. Throws std::runtime_error naming what is wrong.
RolloutInput read_rollout_input(const float*& p, const float* end, const jobs::PpoModel& model);

}  // namespace laof::service
