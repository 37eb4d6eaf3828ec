#pragma once
// A synthetic stage-1 task with a known answer, for tests, the service's tests and the demo.
//   o_t    noise, uniform in [-0.5, 0.5), [3,S,S]
//   a_t    hidden action in {0: up, 1: down, 2: left, 3: right}
//   o_t+1  o_t rolled one pixel in the direction of a_t (wrapping around)
//   flow   a constant colour per action: (0.4,-0.4,0), (-0.4,0.4,0), (0,0.4,-0.4), (0.4,0,0.4)
// Only the motion identifies the action. A flow decoder that ignores the latent can at best
// predict each channel's mean colour: MSE 0.1 (the "no-information" level).
// Data of (step, shard) come from CounterRng(seed, {step, shard}); Batch::actions holds a_t.
#include <cstdint>

#include "methods/trainer.h"

namespace laof::methods {

constexpr float kRollingNoiseNoInformationMse = 0.1f;
BatchSource rolling_noise(int image_size, uint64_t seed);

}  // namespace laof::methods
