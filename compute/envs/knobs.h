#pragma once
// Knobs of every environment: how strong the distractors are, and how frames are rendered.
//
// Lengths are in world units: every task lives in a 64 x 64 world, and one world unit is one
// pixel of a 64 px observation (obs_size / 64 pixels in general). Speeds are world units per
// step. A negative value (or 0 for max_steps) means "the task's default" and is replaced by
// resolve_knobs(); what a knob means per task is listed in tasks.h.
#include <map>
#include <string>

namespace laof::envs {

struct Knobs {
  int obs_size = 64;            // stored observation is obs_size x obs_size RGB
  int render_scale = 1;         // frames, masks and flow are rendered at obs_size * render_scale
                                // and reduced to obs_size by area averaging (tasks.h)
  int distractors = -1;         // number of moving distractors (task-specific meaning)
  double distractor_speed = 1;  // multiplier on the distractors' speeds
  double bg_motion = -1;        // background scroll speed, world units / step (direction random
                                // per episode)
  double color_jitter = -1;     // 0..1: per-episode colour shift of everything but the agent,
                                // and a per-step flicker of the background brightness
  double camera_shake = -1;     // maximum camera offset per step, world units (uniform, per step)
  double lighting = -1;         // 0..1: amplitude of global lighting changes (gain and tint)
  double texture_change = -1;   // per-step probability that the background texture changes
  int max_steps = 0;            // episode length limit (truncation)
  int joints = 3;               // reach: arm joints (2 or 3)
  int objects = 3;              // reach: objects on the table (2..5)
  double push_fraction = 0.5;   // reach: probability that an episode is "push", not "reach"
};

// The knob names as the command line and the file attributes spell them, e.g. "obs_size".
const std::map<std::string, std::string>& knob_help();

// Sets one knob from text; throws std::invalid_argument naming the knob on unknown names or
// bad values (non-numbers, out of range).
void set_knob(Knobs& k, const std::string& name, const std::string& value);

// Replaces the "task default" values by the task's defaults and checks ranges; throws
// std::invalid_argument naming the knob on out-of-range values or an unknown task.
Knobs resolve_knobs(const std::string& task, Knobs k);

// All knobs as name -> text (numbers printed so that set_knob reads them back exactly).
std::map<std::string, std::string> knobs_to_map(const Knobs& k);
// The inverse (e.g. from a manifest's "knobs"); unknown names throw std::invalid_argument.
Knobs knobs_from_map(const std::map<std::string, std::string>& m);

// The same as one line of JSON, e.g. {"obs_size":64,...} (the `knobs` file attribute). Joined
// from knobs_to_map's number texts rather than built with io/json.h: a JSON library would
// print 0.3 where the files have always had 0.29999999999999999, and the attribute's bytes
// are part of the dataset content hashes (tests/envs/test_sticky.cpp).
std::string knobs_to_json(const Knobs& k);

}  // namespace laof::envs
