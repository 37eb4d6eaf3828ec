#pragma once
// A small synthetic scene with exact ground truth, for tests and `laof bench flow` when no
// environment is at hand: a textured green agent sprite (and optionally a purple distractor
// sprite) translating over a static, textured, low-saturation background.
//
// Geometry is in stored pixels. Sprites are axis-aligned squares at integer positions that move
// by integer steps and bounce off the borders, so at the stored size:
//   gt_flow(t) = p_agent(t+1) - p_agent(t) on the agent's pixels at t, the distractor's step on
//   its visible pixels, 0 elsewhere, and 0 on the last frame;  gt_mask(t) = agent's pixels at t.
// Frames are rendered at render size = size * scale and the stored frame is the INTER_AREA
// (box) average of the render, which is exact on sprite pixels because sprite edges fall on
// stored-pixel boundaries. The agent is drawn on top of the distractor.
// Deterministic per seed (laof::nn::CounterRng for the background texture and start positions).
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "data/trajectory.h"

namespace laof::flow {

struct SyntheticOptions {
  int size = 64;             // stored H = W
  int scale = 1;             // render scale: render at size * scale
  int T = 8;                 // frames
  int sprite = 12;           // agent side (stored px)
  cv::Point velocity{2, 1};  // agent step per frame (stored px)
  cv::Point start{-1, -1};   // agent's first position; (-1, -1): random
  bool distractor = true;    // a purple sprite with its own motion
  cv::Point distractor_velocity{-1, 2};
  uint64_t seed = 1;
};

// The trajectory fields set: T, H, W, obs, ta (zeros), done (last = 1), rewards, ep_returns,
// gt_mask, gt_flow. If render is non-null it receives the T frames at the render size (RGB).
data::Trajectory make_synthetic_trajectory(const SyntheticOptions& opt,
                                           std::vector<cv::Mat>* render = nullptr);

}  // namespace laof::flow
