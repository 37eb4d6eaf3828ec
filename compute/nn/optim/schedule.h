#pragma once
// Learning-rate schedule of the paper's code: linear warm-up then linear decay.
//   f(t) = start + (1 - start) * t / warmup                    for t <  warmup
//   f(t) = 1 + (end - 1) * (t - warmup) / (total - warmup)     for warmup <= t < total
//   f(t) = end                                                 for t >= total
//   lr(t) = base_lr * f(t), t = 0-based index of the optimizer step about to be taken.
// Stage 1: base 3e-4, warmup 50, start 0.1, end 0.01. Stage 2: warmup 1000, start 0, end 0.
#include <cstdint>

namespace laof::nn {

struct LrSchedule {
  float base_lr = 3e-4f;
  int64_t warmup_steps = 50;
  int64_t total_steps = 50000;
  float start_factor = 0.1f;
  float end_factor = 0.01f;
  float factor(int64_t t) const;
  float lr(int64_t t) const { return base_lr * factor(t); }
};

}  // namespace laof::nn
