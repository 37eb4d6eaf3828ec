// Action visibility (data/visibility.h) on trajectories built by hand with a known answer.
#include <gtest/gtest.h>

#include "data/visibility.h"

namespace laof::data {
namespace {

// 4x4 frames, grey background, the agent one red pixel at column x[t] of row 1; gt_flow
// at the agent's pixel is flow[t] (the exact motion, possibly sub-pixel). Every window kind:
//   0: moves one pixel right          -> moving, visible
//   1: moves 0.4 px (rounded away)    -> moving, not visible
//   2: stands still, a distractor pixel elsewhere changes -> not moving, not visible
//   3: stands still, its own pixel flickers (colour only)  -> not moving, not visible
//   4: moves one pixel left           -> moving, visible
//   5: moves one pixel right, but done[5] = 1 (episode end inside the group): no window
//   6: moves one pixel left           -> moving, visible
// Windows t = 0..5 except 5 (T = 8 frames, done[7] = 1): 6 windows, 4 moving, 3 visible.
Trajectory hand_made() {
  Trajectory t;
  t.T = 8;
  t.H = t.W = 4;
  const int x[8] = {0, 1, 1, 1, 1, 0, 1, 0};
  const float flow[8] = {1.f, 0.4f, 0.f, 0.f, -1.f, 1.f, -1.f, 0.f};
  const size_t hw = 16;
  t.obs.assign(8 * hw * 3, 100);
  t.gt_mask.assign(8 * hw, 0);
  t.gt_flow.assign(8 * hw * 2, 0.f);
  for (int k = 0; k < 8; ++k) {
    const size_t p = static_cast<size_t>(k) * hw + 4 + static_cast<size_t>(x[k]);  // row 1
    t.obs[3 * p] = 255;
    t.obs[3 * p + 1] = t.obs[3 * p + 2] = 0;
    t.gt_mask[p] = 1;
    t.gt_flow[2 * p] = flow[k];
  }
  t.obs[(3 * hw + 15) * 3] = 7;      // a distractor changes between frames 2 and 3
  t.obs[(4 * hw + 5) * 3 + 1] = 40;  // the agent's pixel (x = 1) flickers in frame 4
  t.ta = {4, 4, 0, 0, 3, 4, 3, 0};
  t.done.assign(8, 0);
  t.done[5] = t.done[7] = 1;
  t.rewards.assign(8, 0.f);
  t.ep_returns.assign(8, 0.f);
  return t;
}

TEST(Visibility, HandMadeTrajectoryWithAKnownAnswer) {
  const Visibility v = action_visibility(hand_made(), "hand");
  EXPECT_EQ(v.windows, 6);
  EXPECT_EQ(v.moving, 4);
  EXPECT_EQ(v.visible, 3);
  EXPECT_DOUBLE_EQ(v.fraction(), 0.5);
  ASSERT_EQ(v.windows_by_action.size(), 5u);
  EXPECT_EQ(v.windows_by_action[4], 2);  // t = 0, 1 (t = 5 is no window)
  EXPECT_EQ(v.visible_by_action[4], 1);
  EXPECT_EQ(v.windows_by_action[0], 2);
  EXPECT_EQ(v.visible_by_action[0], 0);
  EXPECT_EQ(v.windows_by_action[3], 2);
  EXPECT_EQ(v.visible_by_action[3], 2);
  Visibility sum = v;
  sum.add(v);
  EXPECT_EQ(sum.visible, 6);
  EXPECT_EQ(sum.visible_by_action[3], 4);
}

TEST(Visibility, AgentMovingInExactlyKOfNWindows) {
  // A 1-pixel agent on an 8x8 grid that steps one pixel right in windows t % 3 == 0 only.
  Trajectory t;
  t.T = 31;
  t.H = t.W = 8;
  const size_t hw = 64;
  t.obs.assign(static_cast<size_t>(t.T) * hw * 3, 0);
  t.gt_mask.assign(static_cast<size_t>(t.T) * hw, 0);
  t.gt_flow.assign(static_cast<size_t>(t.T) * hw * 2, 0.f);
  int x = 0, moves = 0;
  for (int k = 0; k < t.T; ++k) {
    const size_t p = static_cast<size_t>(k) * hw + static_cast<size_t>(x % 8);
    t.obs[3 * p + 1] = 200;
    t.gt_mask[p] = 1;
    if (k % 3 == 0 && k + 1 < t.T) {
      t.gt_flow[2 * p] = (x % 8 == 7) ? -7.f : 1.f;
      ++x;
      ++moves;
    }
  }
  t.ta.assign(static_cast<size_t>(t.T), 0);
  t.done.assign(static_cast<size_t>(t.T), 0);
  t.done.back() = 1;
  const Visibility v = action_visibility(t, "steps");
  EXPECT_EQ(v.windows, 30);
  EXPECT_EQ(moves, 10);
  EXPECT_EQ(v.moving, 10);
  EXPECT_EQ(v.visible, 10);
}

TEST(Visibility, NeedsTheGroundTruthAndSaysWhichFieldIsMissing) {
  Trajectory t = hand_made();
  t.gt_flow.clear();
  try {
    action_visibility(t, "f.hdf5: group 'demo3'");
    ADD_FAILURE() << "accepted a trajectory without gt_flow";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("demo3"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("gt_flow"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace laof::data
