#include "envs/env.h"

#include <cmath>
#include <stdexcept>

#include "envs/palette.h"
#include "envs/task_classes.h"

namespace laof::envs {
namespace {

// Stream ids of an episode's random streams (CounterRng(seed, {id})).
constexpr uint64_t kLayoutStream = 0x4c41594f5554ull;    // "LAYOUT"
constexpr uint64_t kDynamicsStream = 0x44594e414d53ull;  // "DYNAMS"
constexpr uint64_t kDistractStream = 0x44495354524eull;  // "DISTRN"
constexpr uint64_t kVisualStream = 0x56495355414cull;    // "VISUAL"

}  // namespace

Env::Env(const TaskInfo& info, const Knobs& resolved) : info_(info), knobs_(resolved) {
  renderer_.configure(knobs_.obs_size, knobs_.render_scale, true);
}

ActionSpace Env::action_space() const {
  if (info_.discrete) return {true, kNumDiscreteActions};
  return {false, knobs_.joints};
}

void Env::set_ground_truth(bool on) {
  if (on == renderer_.ground_truth()) return;
  for (auto& c : bg_cache_) c.clear();
  renderer_.configure(knobs_.obs_size, knobs_.render_scale, on);
  started_ = false;  // buffers were reallocated: a new reset() is needed
}

Rgb Env::jitter(Rgb c, int slot) const {
  if (knobs_.color_jitter <= 0) return c;
  const auto i = static_cast<size_t>((slot % 16 + 16) % 16) * 3;
  palette::Hsv h = palette::to_hsv(c);
  h.h += 12.f * jitter_[i];
  h.s = std::clamp(h.s * (1.f + 0.3f * jitter_[i + 1]), 0.f, 1.f);
  h.v = std::clamp(h.v * (1.f + 0.35f * jitter_[i + 2]), 0.f, 1.f);
  return palette::to_rgb(h);
}

void Env::reset(uint64_t seed) {
  seed_ = seed;
  t_ = 0;
  done_ = false;
  success_ = false;
  return_ = 0;
  nn::CounterRng layout(seed, {kLayoutStream});
  dyn_ = nn::CounterRng(seed, {kDynamicsStream});
  distract_ = nn::CounterRng(seed, {kDistractStream});
  visual_ = nn::CounterRng(seed, {kVisualStream});
  // Visual effects, fixed per episode.
  const auto jit = static_cast<float>(knobs_.color_jitter);
  for (auto& j : jitter_) j = jit * (2 * visual_.uniform() - 1);
  const double dir = kTwoPi * visual_.uniform();
  bg_vx_ = knobs_.bg_motion * std::cos(dir);
  bg_vy_ = knobs_.bg_motion * std::sin(dir);
  bg_x_ = 64.0 * visual_.uniform();
  bg_y_ = 64.0 * visual_.uniform();
  for (size_t c = 0; c < 3; ++c) {
    light_phase_[c] = static_cast<float>(kTwoPi * visual_.uniform());
    light_speed_[c] = 0.03f + 0.05f * visual_.uniform();
  }
  light_phase0_ = static_cast<float>(kTwoPi * visual_.uniform());
  // Backgrounds: one of kBackgroundVariants texture sets (cached: building one costs more than
  // an episode of leap), regenerated per episode only when colour jitter recolours them.
  const auto variant = static_cast<size_t>(visual_.uniform_index(kBackgroundVariants));
  nn::CounterRng tiles_rng(nn::hash_u64(0x4247u, variant, static_cast<uint64_t>(render_size())));
  std::vector<cv::Mat> tiles;
  if (knobs_.color_jitter > 0) {
    tiles = make_backgrounds(tiles_rng);
  } else {
    if (bg_cache_[variant].empty()) bg_cache_[variant] = make_backgrounds(tiles_rng);
    tiles = bg_cache_[variant];
  }
  num_tiles_ = std::max<int>(1, static_cast<int>(tiles.size()));
  bg_tile_ = 0;
  renderer_.set_background_tiles(std::move(tiles));
  renderer_.clear_static();
  static_dirty_ = false;
  task_reset(layout);
  started_ = true;
  render_frame(true);
}

StepResult Env::step(std::span<const float> values) {
  return step(Action::continuous(std::vector<float>(values.begin(), values.end())));
}

StepResult Env::step(const Action& a) {
  if (!started_) throw std::logic_error(name() + ": step() before reset()");
  if (done_) throw std::logic_error(name() + ": step() after the episode ended; call reset()");
  StepResult r;
  r.action = a;
  if (info_.discrete) {
    if (!a.values.empty())
      throw std::invalid_argument(name() + ": discrete task got a continuous action");
    if (a.index < 0 || a.index >= kNumDiscreteActions)
      throw std::invalid_argument(name() + ": action " + std::to_string(a.index) +
                                  " is outside 0.." + std::to_string(kNumDiscreteActions - 1));
  } else {
    if (static_cast<int>(a.values.size()) != knobs_.joints)
      throw std::invalid_argument(name() + ": expected " + std::to_string(knobs_.joints) +
                                  " action values, got " + std::to_string(a.values.size()));
    for (float& v : r.action.values) {
      if (!std::isfinite(v)) throw std::invalid_argument(name() + ": non-finite action value");
      v = std::clamp(v, -1.f, 1.f);
    }
    r.action.index = 0;
  }
  const Outcome o = task_step(r.action);
  ++t_;
  return_ += o.reward;
  bg_x_ += bg_vx_;
  bg_y_ += bg_vy_;
  if (knobs_.texture_change > 0 && num_tiles_ > 1 && visual_.uniform() < knobs_.texture_change)
    bg_tile_ = (bg_tile_ + 1 +
                static_cast<int>(visual_.uniform_index(static_cast<uint64_t>(num_tiles_ - 1)))) %
               num_tiles_;
  r.reward = o.reward;
  r.terminal = o.terminal;
  r.truncated = !o.terminal && t_ >= knobs_.max_steps;
  r.done = r.terminal || r.truncated;
  success_ = o.success;
  done_ = r.done;
  render_frame(false);
  return r;
}

void Env::render_frame(bool first) {
  if (static_dirty_) {
    static_scene_.clear();
    build_static(static_scene_);
    renderer_.set_static(static_scene_);
    static_dirty_ = false;
  }
  scene_.clear();
  build_scene(scene_);
  scene_.bg_x = bg_x_;
  scene_.bg_y = bg_y_;
  scene_.bg_tile = bg_tile_;
  if (knobs_.color_jitter > 0)
    scene_.bg_gain =
        1.f + static_cast<float>(knobs_.color_jitter) * 0.25f * (2 * visual_.uniform() - 1);
  if (knobs_.lighting > 0) {
    const auto L = static_cast<float>(knobs_.lighting);
    const float tt = static_cast<float>(t_);
    const float common = 1.f + 0.4f * L * std::sin(light_phase0_ + 0.05f * tt);
    for (size_t c = 0; c < 3; ++c)
      scene_.light[c] =
          common * (1.f + 0.15f * L * std::sin(light_phase_[c] + light_speed_[c] * tt));
  }
  int sx = 0, sy = 0;
  if (knobs_.camera_shake > 0) {
    const double a = knobs_.camera_shake * px();
    sx = static_cast<int>(std::lround(a * (2 * visual_.uniform() - 1)));
    sy = static_cast<int>(std::lround(a * (2 * visual_.uniform() - 1)));
  }
  renderer_.render(scene_, sx, sy, first);
}

const std::vector<TaskInfo>& all_tasks() {
  static const std::vector<TaskInfo> tasks = [] {
    std::vector<TaskInfo> v;
    TaskInfo fish{"fish", true, "green", {}, 40, 0.01};
    fish.defaults.distractors = 8;
    fish.defaults.max_steps = 400;
    TaskInfo chase{"chase", true, "purple", {}, 12, 0.02};
    chase.defaults.distractors = 3;
    chase.defaults.max_steps = 400;
    TaskInfo leap{"leap", true, "orange-white", {}, 4, 0.008};
    leap.defaults.distractors = 2;
    leap.defaults.max_steps = 200;
    TaskInfo heist{"heist", true, "green", {}, 16, 0.01};
    heist.defaults.distractors = 0;
    heist.defaults.max_steps = 500;
    TaskInfo reach{"reach", false, "yellow", {}, 8, 0.05};
    reach.defaults.distractors = 2;
    reach.defaults.lighting = 0.3;
    reach.defaults.texture_change = 0.02;
    reach.defaults.max_steps = 150;
    v = {fish, chase, leap, heist, reach};
    return v;
  }();
  return tasks;
}

const TaskInfo& task_info(const std::string& name) {
  for (const TaskInfo& t : all_tasks())
    if (t.name == name) return t;
  std::string names;
  for (const TaskInfo& t : all_tasks()) names += (names.empty() ? "" : ", ") + t.name;
  throw std::invalid_argument("unknown task '" + name + "' (tasks: " + names + ")");
}

int task_discrete_actions(const std::string& name) {
  for (const TaskInfo& t : all_tasks())
    if (t.name == name) return t.discrete ? kNumDiscreteActions : 0;
  return 0;
}

std::unique_ptr<Env> make_env(const std::string& task, const Knobs& knobs) {
  const TaskInfo& info = task_info(task);
  const Knobs k = resolve_knobs(task, knobs);
  if (task == "fish") return make_fish(info, k);
  if (task == "chase") return make_chase(info, k);
  if (task == "leap") return make_leap(info, k);
  if (task == "heist") return make_heist(info, k);
  return make_reach(info, k);
}

}  // namespace laof::envs
