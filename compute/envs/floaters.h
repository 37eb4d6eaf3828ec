#pragma once
// Drifting blobs: moving distractors that take no part in the game (heist, reach).
// Each moves in a straight line at its own speed, bounces off the world's borders and turns
// by a random small angle now and then. Pixel-rigid, so their flow is exact.
#include <cstdint>
#include <vector>

#include "envs/render.h"
#include "nn/rng.h"

namespace laof::envs {

class Floaters {
 public:
  // n blobs of radius 2.5..5 units, speeds (0.3..1.0) * speed units per step, colours drawn
  // from `colors`.
  void reset(int n, double speed, const std::vector<Rgb>& colors, nn::CounterRng& rng);
  void step(nn::CounterRng& rng);
  // Adds them to the scene with keys key_base + i.
  void draw(Scene& s, uint32_t key_base) const;

 private:
  struct Blob {
    double x, y, vx, vy, r;
    int shape;
    Rgb color;
  };
  std::vector<Blob> blobs_;
};

}  // namespace laof::envs
