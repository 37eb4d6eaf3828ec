#include "nn/optim/schedule.h"

namespace laof::nn {

float LrSchedule::factor(int64_t t) const {
  if (t < 0) t = 0;
  if (t < warmup_steps)
    return start_factor +
           (1.f - start_factor) * static_cast<float>(t) / static_cast<float>(warmup_steps);
  if (t >= total_steps) return end_factor;
  const int64_t span = total_steps - warmup_steps;
  if (span <= 0) return end_factor;
  return 1.f + (end_factor - 1.f) * static_cast<float>(t - warmup_steps) / static_cast<float>(span);
}

}  // namespace laof::nn
