#pragma once
// The five benchmark tasks, their agent colours and their defaults.
//
// | task  | actions            | agent colour prompt | agent looks like                          |
// |-------|--------------------|---------------------|-------------------------------------------|
// | fish  | 9 discrete         | "green"             | green fish with a black eye               |
// | chase | 9 discrete         | "purple"            | purple disc with a white dot              |
// | leap  | 9 discrete         | "orange-white"      | orange frog with a white stripe and eyes  |
// | heist | 9 discrete         | "green"             | green square with a dark visor            |
// | reach | `joints` in [-1,1] | "yellow"            | yellow arm (links, joints, gripper ring)  |
// The colour is used by nothing else in that task, with the default colour jitter (0) and with
// any jitter: jitter only shifts non-agent colours, and never into the agent's hue (palette.h).
// Lighting changes (`lighting` knob) scale every pixel, the agent's too.
//
// What the `distractors` knob counts (default in brackets), all moving on their own:
//   fish:  other fish on screen [8]; they cross the screen at random speeds
//   chase: enemies [3], wandering the maze
//   leap:  cars or logs per lane [2] (at least 1: the river needs logs)
//   heist: drifting blobs over the maze [0]: by default heist has static distractors only
//          (coloured floor marks)
//   reach: moving background objects [2]
// `reach` also defaults to lighting 0.3 and texture_change 0.02; every other visual knob
// defaults to 0 (none).
//
// Actions (discrete tasks): 0 noop, 1 up, 2 down, 3 left, 4 right, 5 up-left, 6 up-right,
// 7 down-left, 8 down-right ("up" is -y in the image). Continuous (reach): joint velocities in
// [-1, 1] per joint, 0.06 rad per step at 1; values outside are clipped.
#include <array>
#include <string>
#include <vector>

namespace laof::envs {

inline constexpr int kNumDiscreteActions = 9;

struct Direction {
  int dx, dy;
  const char* name;
};
inline constexpr std::array<Direction, kNumDiscreteActions> kDirections = {{{0, 0, "noop"},
                                                                            {0, -1, "up"},
                                                                            {0, 1, "down"},
                                                                            {-1, 0, "left"},
                                                                            {1, 0, "right"},
                                                                            {-1, -1, "up-left"},
                                                                            {1, -1, "up-right"},
                                                                            {-1, 1, "down-left"},
                                                                            {1, 1, "down-right"}}};

struct TaskDefaults {
  int distractors = 0;
  double bg_motion = 0, color_jitter = 0, camera_shake = 0, lighting = 0, texture_change = 0;
  int max_steps = 400;
};

struct TaskInfo {
  std::string name;
  bool discrete = true;
  std::string agent_prompt;  // colour prompt that finds the agent (issue 4's masks)
  TaskDefaults defaults;
  int max_distractors = 32;
  double flow_sigma = 0.01;  // suggested sigma for flow-to-RGB (paper Sec. 4.3 analogue)
};

// All tasks, in the order above.
const std::vector<TaskInfo>& all_tasks();
// The task named `name`; throws std::invalid_argument listing the tasks if there is none.
const TaskInfo& task_info(const std::string& name);
// kNumDiscreteActions when `name` is one of the discrete tasks above, else 0 (a dataset
// recorded elsewhere: its action ids mean nothing here).
int task_discrete_actions(const std::string& name);

}  // namespace laof::envs
