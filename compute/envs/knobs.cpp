#include "envs/knobs.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "envs/tasks.h"

namespace laof::envs {
namespace {

double parse_double(const std::string& name, const std::string& v) {
  size_t used = 0;
  double x = 0;
  try {
    x = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != v.size() || !std::isfinite(x))
    throw std::invalid_argument("knob '" + name + "': '" + v + "' is not a number");
  return x;
}

int parse_int(const std::string& name, const std::string& v) {
  const double x = parse_double(name, v);
  if (x != std::floor(x) || std::fabs(x) > 1e9)
    throw std::invalid_argument("knob '" + name + "': '" + v + "' is not an integer");
  return static_cast<int>(x);
}

std::string num(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

void check(bool ok, const std::string& name, const std::string& what) {
  if (!ok) throw std::invalid_argument("knob '" + name + "' " + what);
}

}  // namespace

const std::map<std::string, std::string>& knob_help() {
  static const std::map<std::string, std::string> help = {
      {"obs_size", "stored frame size in pixels (16..512, default 64)"},
      {"render_scale", "render and compute ground truth at obs_size * render_scale (1..8)"},
      {"distractors", "number of moving distractors (task-specific, see tasks.h)"},
      {"distractor_speed", "speed multiplier of the moving distractors (0..5)"},
      {"bg_motion", "background scroll speed, world units per step (0..4)"},
      {"color_jitter", "colour shift and background flicker, 0..1"},
      {"camera_shake", "camera offset per step, world units (0..4)"},
      {"lighting", "global lighting change amplitude, 0..1"},
      {"texture_change", "per-step probability of a background texture change, 0..1"},
      {"max_steps", "episode length limit (1..100000)"},
      {"joints", "reach: arm joints, 2 or 3"},
      {"objects", "reach: objects on the table, 2..5"},
      {"push_fraction", "reach: fraction of push episodes, 0..1"},
  };
  return help;
}

void set_knob(Knobs& k, const std::string& name, const std::string& v) {
  if (name == "obs_size") {
    k.obs_size = parse_int(name, v);
  } else if (name == "render_scale") {
    k.render_scale = parse_int(name, v);
  } else if (name == "distractors") {
    k.distractors = parse_int(name, v);
  } else if (name == "distractor_speed") {
    k.distractor_speed = parse_double(name, v);
  } else if (name == "bg_motion") {
    k.bg_motion = parse_double(name, v);
  } else if (name == "color_jitter") {
    k.color_jitter = parse_double(name, v);
  } else if (name == "camera_shake") {
    k.camera_shake = parse_double(name, v);
  } else if (name == "lighting") {
    k.lighting = parse_double(name, v);
  } else if (name == "texture_change") {
    k.texture_change = parse_double(name, v);
  } else if (name == "max_steps") {
    k.max_steps = parse_int(name, v);
  } else if (name == "joints") {
    k.joints = parse_int(name, v);
  } else if (name == "objects") {
    k.objects = parse_int(name, v);
  } else if (name == "push_fraction") {
    k.push_fraction = parse_double(name, v);
  } else {
    throw std::invalid_argument("unknown knob '" + name + "'");
  }
}

Knobs resolve_knobs(const std::string& task, Knobs k) {
  const TaskInfo& info = task_info(task);  // throws on unknown tasks
  const TaskDefaults& d = info.defaults;
  if (k.distractors < 0) k.distractors = d.distractors;
  if (k.bg_motion < 0) k.bg_motion = d.bg_motion;
  if (k.color_jitter < 0) k.color_jitter = d.color_jitter;
  if (k.camera_shake < 0) k.camera_shake = d.camera_shake;
  if (k.lighting < 0) k.lighting = d.lighting;
  if (k.texture_change < 0) k.texture_change = d.texture_change;
  if (k.max_steps <= 0) k.max_steps = d.max_steps;
  check(k.obs_size >= 16 && k.obs_size <= 512, "obs_size", "must be in 16..512");
  check(k.render_scale >= 1 && k.render_scale <= 8, "render_scale", "must be in 1..8");
  check(k.obs_size * k.render_scale <= 2048, "render_scale",
        "gives a render size above 2048 px (obs_size * render_scale)");
  check(k.distractors <= info.max_distractors, "distractors",
        "must be at most " + std::to_string(info.max_distractors) + " for " + task);
  check(k.distractor_speed >= 0 && k.distractor_speed <= 5, "distractor_speed", "must be in 0..5");
  check(k.bg_motion <= 4, "bg_motion", "must be in 0..4");
  check(k.color_jitter <= 1, "color_jitter", "must be in 0..1");
  check(k.camera_shake <= 4, "camera_shake", "must be in 0..4");
  check(k.lighting <= 1, "lighting", "must be in 0..1");
  check(k.texture_change <= 1, "texture_change", "must be in 0..1");
  check(k.max_steps <= 100000, "max_steps", "must be in 1..100000");
  check(k.joints == 2 || k.joints == 3, "joints", "must be 2 or 3");
  check(k.objects >= 2 && k.objects <= 5, "objects", "must be in 2..5");
  check(k.push_fraction >= 0 && k.push_fraction <= 1, "push_fraction", "must be in 0..1");
  return k;
}

std::map<std::string, std::string> knobs_to_map(const Knobs& k) {
  return {
      {"obs_size", std::to_string(k.obs_size)},
      {"render_scale", std::to_string(k.render_scale)},
      {"distractors", std::to_string(k.distractors)},
      {"distractor_speed", num(k.distractor_speed)},
      {"bg_motion", num(k.bg_motion)},
      {"color_jitter", num(k.color_jitter)},
      {"camera_shake", num(k.camera_shake)},
      {"lighting", num(k.lighting)},
      {"texture_change", num(k.texture_change)},
      {"max_steps", std::to_string(k.max_steps)},
      {"joints", std::to_string(k.joints)},
      {"objects", std::to_string(k.objects)},
      {"push_fraction", num(k.push_fraction)},
  };
}

Knobs knobs_from_map(const std::map<std::string, std::string>& m) {
  Knobs k;
  for (const auto& [name, v] : m) set_knob(k, name, v);
  return k;
}

std::string knobs_to_json(const Knobs& k) {
  std::string s = "{";
  bool first = true;
  for (const auto& [name, value] : knobs_to_map(k)) {
    if (!first) s += ",";
    first = false;
    s += "\"" + name + "\":" + value;
  }
  return s + "}";
}

}  // namespace laof::envs
