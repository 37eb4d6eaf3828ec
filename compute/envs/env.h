#pragma once
// The environment interface: one class for every task, stepped by any policy.
//
//   auto env = make_env("fish", knobs);     // knobs.h; tasks.h lists the tasks
//   env->reset(seed);                       // o_0: obs(), mask()
//   while (!env->done()) {
//     StepResult r = env->step(action);     // a_t -> r_t, done_t; now obs() = o_t+1 and
//   }                                       // flow() = the flow o_t -> o_t+1
//
// Everything is a pure function of (task, knobs, seed, actions): the same inputs give the same
// frames, masks, flows and rewards bit for bit. Randomness comes from counter-based streams
// (compute/nn/rng.h) keyed by the seed: the layout, the dynamics, the moving distractors and
// the purely visual effects (shake, jitter, lighting) each have their own stream, so e.g.
// turning camera shake on does not change the game.
//
// Images are RGB, HWC, uint8, obs_size x obs_size. mask() is 1 on the agent's pixels of the
// current frame. flow() is (u, v) = (dx, dy) in stored pixels per pixel of the PREVIOUS frame
// (render.h defines it exactly, occlusions and objects that leave or enter included); after
// reset() it is zero. Ground truth (mask, flow) costs time; set_ground_truth(false) skips it.
// Bit-for-bit reproducibility holds on machines with the same math library (the renderer and
// some tasks use std::sin / std::cos). An Env is not thread-safe: use one per thread.
#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "envs/knobs.h"
#include "envs/render.h"
#include "envs/tasks.h"
#include "nn/rng.h"

namespace laof::envs {

// An action: `index` for discrete tasks (0..8, tasks.h), `values` for continuous ones.
struct Action {
  int index = 0;
  std::vector<float> values;
  static Action discrete(int i) { return Action{i, {}}; }
  static Action continuous(std::vector<float> v) { return Action{0, std::move(v)}; }
};

struct ActionSpace {
  bool discrete = true;
  int n = kNumDiscreteActions;  // number of actions (discrete) or dimension (continuous)
};

struct StepResult {
  float reward = 0;
  bool done = false;       // terminal or truncated; the episode is over
  bool terminal = false;   // the game ended (death, win, success)
  bool truncated = false;  // max_steps reached
  Action action;           // the action as applied (continuous values clipped to [-1, 1])
};

class Env {
 public:
  virtual ~Env() = default;
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  const TaskInfo& info() const { return info_; }
  const std::string& name() const { return info_.name; }
  const Knobs& knobs() const { return knobs_; }  // resolved
  ActionSpace action_space() const;

  // Starts an episode; the whole episode is a function of `seed` and the actions taken.
  void reset(uint64_t seed);
  // Applies an action. Throws std::logic_error if the episode is over or reset() was not
  // called, std::invalid_argument for a wrong kind of action, an index outside 0..8, a wrong
  // number of values, or a non-finite value.
  StepResult step(const Action& a);
  StepResult step(int index) { return step(Action::discrete(index)); }
  StepResult step(std::span<const float> values);

  int obs_size() const { return renderer_.obs_size(); }
  int render_size() const { return renderer_.render_size(); }
  std::span<const uint8_t> obs() const { return renderer_.obs(); }
  std::span<const uint8_t> mask() const { return renderer_.mask(); }
  std::span<const float> flow() const { return renderer_.flow(); }
  std::span<const uint8_t> render_obs() const { return renderer_.render_obs(); }
  const Renderer& renderer() const { return renderer_; }

  void set_ground_truth(bool on);
  bool ground_truth() const { return renderer_.ground_truth(); }

  uint64_t seed() const { return seed_; }
  int t() const { return t_; }  // steps taken in this episode
  bool done() const { return done_; }
  bool started() const { return started_; }
  double episode_return() const { return return_; }
  // True when the episode ended in a win / success (reach: the instruction was fulfilled).
  bool success() const { return success_; }
  // The instruction of this episode (`reach`), empty otherwise.
  virtual std::string instruction() const { return {}; }

  // The scripted expert's action in the current state (uses the true state; deterministic).
  virtual Action expert_action() const = 0;

 protected:
  Env(const TaskInfo& info, const Knobs& resolved);

  struct Outcome {
    float reward = 0;
    bool terminal = false;
    bool success = false;
  };
  // Task hooks. task_reset draws the layout from `layout` and may use the other streams of
  // this class; task_step advances the world by one step.
  virtual void task_reset(nn::CounterRng& layout) = 0;
  virtual Outcome task_step(const Action& a) = 0;
  // Adds the task's dynamic objects (and ghosts) to scene_ (background fields are set by Env).
  virtual void build_scene(Scene& scene) const = 0;
  // The static layer changed (call from task_reset / task_step): it is redrawn before the
  // next frame through build_static().
  void mark_static_dirty() { static_dirty_ = true; }
  virtual void build_static(Scene& scene) const { (void)scene; }
  // Background tiles for this episode (R x R RGB); called on reset.
  virtual std::vector<cv::Mat> make_backgrounds(nn::CounterRng& visual) const = 0;

  double px() const { return renderer_.units_to_px(); }
  nn::CounterRng& dynamics_rng() { return dyn_; }
  nn::CounterRng& distractor_rng() { return distract_; }
  // Colour jitter for non-agent colours, fixed per episode: shifts each channel by up to
  // color_jitter * 60 (deterministic per `slot`, so a colour keeps its shift all episode).
  Rgb jitter(Rgb c, int slot) const;

  TaskInfo info_;
  Knobs knobs_;

 private:
  void render_frame(bool first);

  Renderer renderer_;
  Scene scene_, static_scene_;
  nn::CounterRng dyn_{0}, distract_{0}, visual_{0};
  uint64_t seed_ = 0;
  int t_ = 0;
  bool done_ = false, started_ = false, success_ = false, static_dirty_ = false;
  double return_ = 0;
  double bg_x_ = 0, bg_y_ = 0, bg_vx_ = 0, bg_vy_ = 0;
  int bg_tile_ = 0, num_tiles_ = 1;
  static constexpr int kBackgroundVariants = 8;
  std::array<std::vector<cv::Mat>, kBackgroundVariants> bg_cache_;
  std::array<float, 16 * 3> jitter_{};
  std::array<float, 3> light_phase_{}, light_speed_{};
  float light_phase0_ = 0;
};

// Creates a task by name with the given knobs (resolved against the task's defaults); throws
// std::invalid_argument naming the task or knob on errors.
std::unique_ptr<Env> make_env(const std::string& task, const Knobs& knobs = {});

}  // namespace laof::envs
