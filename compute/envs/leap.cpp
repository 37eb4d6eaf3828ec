// leap (in the spirit of LEAPER / Frogger): cross lanes of cars, then a river on logs.
//
// Ten rows of 6.4 units: row 0 the goal (grass), rows 1-3 river (logs), row 4 a median, rows
// 5-8 road (cars), row 9 the start. Agent: orange frog with a white stripe and white eyes,
// 4.4 units wide. Up / down hop one row per step (diagonals: hop and move 1.6 units
// sideways); left / right move 1.6 units. On a log the frog is carried with it. In the river
// off a log, or touching a car: the episode ends. Reaching row 0: +10, terminal, success.
// Lanes (`distractors` objects each, default 2) move at (0.35..0.95) * distractor_speed units
// per step, alternating direction; objects loop over 112 units, so they leave and re-enter
// off-screen (a new key each lap).
// Expert: exhaustive 5-step look-ahead over {noop, up, down, left, right} with the lanes'
// exact future positions, maximising progress and survival, minus a penalty for states where
// a random action would be fatal (robust to the data policy's epsilon-random actions).
#include <cmath>
#include <limits>

#include "envs/background.h"
#include "envs/palette.h"
#include "envs/task_classes.h"

namespace laof::envs {
namespace leap_task {

constexpr double kRow = 6.4, kSide = 1.6, kHalf = 2.2;
constexpr double kLoop = 112, kLoopStart = -24;  // object left edges live in [-24, 88)
constexpr int kRows = 10;
constexpr uint32_t kAgentKey = 1;
constexpr double kRiskWeight = 1.5;

bool is_river(int row) {
  return row >= 1 && row <= 3;
}
bool is_road(int row) {
  return row >= 5 && row <= 8;
}

class Leap final : public Env {
 public:
  Leap(const TaskInfo& info, const Knobs& k) : Env(info, k) {}

  Action expert_action() const override {
    static constexpr int kActs[5] = {1, 0, 3, 4, 2};  // up first: ties prefer progress
    double best = -std::numeric_limits<double>::infinity();
    int best_a = 0;
    for (int a : kActs) {
      double v = search({x_, row_}, a, 1, 5);
      // Robustness to the epsilon-random actions of the data policy: prefer states where few
      // of the 9 actions would kill the frog at the next step.
      const State n = advance({x_, row_}, a, 0);
      if (alive(n, 1))
        for (int b = 0; b < kNumDiscreteActions; ++b)
          if (!alive(advance(n, b, 1), 2)) v -= kRiskWeight;
      if (v > best + 1e-9) best = v, best_a = a;
    }
    return Action::discrete(best_a);
  }

 protected:
  struct Obj {
    uint32_t key;
    double x, len;  // left edge
  };
  struct Lane {
    int row;
    double v;
    std::vector<Obj> objs;
    Rgb color;
  };
  struct State {
    double x;
    int row;
  };

  void task_reset(nn::CounterRng& layout) override {
    x_ = 32;
    row_ = 9;
    next_key_ = 1000;
    lanes_.clear();
    const int n = std::max(1, knobs_.distractors);
    int dir = layout.uniform() < 0.5 ? 1 : -1;
    const Rgb car_colors[4] = {palette::kBlue, palette::kPink, palette::kCyan, palette::kPurple};
    for (int row = 1; row <= 8; ++row) {
      if (row == 4) continue;
      Lane l;
      l.row = row;
      l.v = dir * (0.35 + 0.6 * layout.uniform()) * knobs_.distractor_speed;
      dir = -dir;
      const bool river = is_river(row);
      const int ci = static_cast<int>(layout.uniform_index(4));
      l.color = river ? jitter({92, 72, 56}, 4) : jitter(car_colors[ci], 5 + ci);
      const double phase = kLoop * layout.uniform();
      for (int i = 0; i < n; ++i) {
        Obj o;
        o.key = next_key_++;
        o.len = river ? 13 + 6 * layout.uniform() : 5 + 3 * layout.uniform();
        o.x = wrap(phase + i * kLoop / n + 0.25 * kLoop / n * layout.uniform());
        l.objs.push_back(o);
      }
      lanes_.push_back(l);
    }
    mark_static_dirty();
  }

  Outcome task_step(const Action& a) override {
    ghosts_.clear();
    Outcome o;
    const State s = advance({x_, row_}, a.index, 0);
    for (Lane& l : lanes_)
      for (Obj& ob : l.objs) {
        const double nx = ob.x + l.v;
        if (nx >= kLoopStart + kLoop || nx < kLoopStart) {  // a lap: off-screen, new identity
          ghosts_.push_back({ob.key, nx, l.row * kRow, 0});
          ob.key = next_key_++;
          ob.x = wrap(nx);
        } else {
          ob.x = nx;
        }
      }
    x_ = s.x;
    row_ = s.row;
    if (!alive(s, 0)) {
      o.terminal = true;
    } else if (row_ == 0) {
      o.reward = 10;
      o.terminal = true;
      o.success = true;
    }
    return o;
  }

  void build_static(Scene& s) const override {
    s.begin(2, 0, 0);
    const Rgb grass = jitter({50, 110, 45}, 0), road = jitter({58, 58, 62}, 1);
    const Rgb mark = jitter({110, 110, 100}, 2), goal = jitter({80, 150, 60}, 3);
    for (int row = 0; row < kRows; ++row) {
      const auto y0 = static_cast<float>(row * kRow), y1 = static_cast<float>((row + 1) * kRow);
      if (is_river(row)) continue;  // the background (water) shows through
      s.rect(0, y0, 64, y1, row == 0 ? goal : (is_road(row) ? road : grass));
      if (is_road(row) && row < 8)
        for (int k = 0; k < 8; ++k) s.rect(k * 8.f + 2, y1 - 0.5f, k * 8.f + 5, y1 + 0.5f, mark);
    }
  }

  void build_scene(Scene& s) const override {
    for (const Lane& l : lanes_)
      for (const Obj& ob : l.objs) {
        s.begin(ob.key, ob.x, l.row * kRow);
        const auto len = static_cast<float>(ob.len);
        if (is_river(l.row)) {
          s.rect(0, 0.9f, len, 5.5f, l.color);
          s.rect(1, 2.4f, len - 1, 3.0f, palette::scale(l.color, 0.7f));
        } else {
          s.rect(0, 1.0f, len, 5.4f, l.color);
          s.rect(len * 0.3f, 1.8f, len * 0.7f, 4.6f, palette::scale(l.color, 0.6f));
        }
      }
    for (const Ghost& g : ghosts_) s.ghost(g.key, g.x, g.y);
    s.begin(kAgentKey, x_, row_ * kRow + kRow / 2, true);
    s.rect(-2.2f, -2.2f, 2.2f, 2.2f, palette::kLeapAgent);
    s.rect(-2.2f, -0.2f, 2.2f, 0.8f, palette::kWhite);
    s.rect(-1.8f, -2.2f, -0.6f, -1.0f, palette::kWhite);
    s.rect(0.6f, -2.2f, 1.8f, -1.0f, palette::kWhite);
  }

  std::vector<cv::Mat> make_backgrounds(nn::CounterRng& rng) const override {
    return {tile_waves(render_size(), jitter({25, 55, 140}, 6), jitter({45, 95, 180}, 7), 5, rng),
            tile_noise(render_size(), jitter({20, 50, 130}, 6), jitter({50, 100, 175}, 7), rng)};
  }

 private:
  static double wrap(double x) {
    double w = std::fmod(x - kLoopStart, kLoop);
    if (w < 0) w += kLoop;
    return w + kLoopStart;
  }

  // Left edge of an object `k` steps after now.
  static double at(const Obj& o, const Lane& l, int k) { return wrap(o.x + k * l.v); }

  const Lane* lane_of(int row) const {
    for (const Lane& l : lanes_)
      if (l.row == row) return &l;
    return nullptr;
  }

  // The state after taking `a` in state s, k steps after now (lanes at k before the step).
  State advance(State s, int a, int k) const {
    if (const Lane* l = lane_of(s.row); l != nullptr && is_river(s.row))
      for (const Obj& o : l->objs) {
        const double ox = at(o, *l, k);
        if (s.x >= ox && s.x <= ox + o.len) {
          s.x += l->v;  // carried
          break;
        }
      }
    const Direction& d = kDirections[static_cast<size_t>(a)];
    s.x = std::clamp(s.x + kSide * d.dx, 2.0, 62.0);
    s.row = std::clamp(s.row + d.dy, 0, kRows - 1);
    return s;
  }

  // Whether the frog is alive in state s with the lanes k steps after now.
  bool alive(State s, int k) const {
    const Lane* l = lane_of(s.row);
    if (l == nullptr) return true;
    if (is_river(s.row)) {
      for (const Obj& o : l->objs) {
        const double ox = at(o, *l, k);
        if (s.x >= ox && s.x <= ox + o.len) return true;
      }
      return false;
    }
    for (const Obj& o : l->objs) {
      const double ox = at(o, *l, k);
      if (s.x + kHalf > ox && s.x - kHalf < ox + o.len) return false;
    }
    return true;
  }

  // Value of taking `a` at depth `k` (lanes k-1 steps ahead before the move).
  double search(State s, int a, int k, int depth) const {
    const State n = advance(s, a, k - 1);
    if (!alive(n, k)) return -1000.0 + k;  // later deaths are less bad
    if (n.row == 0) return 1000.0 - k;
    double v = -10.0 * n.row - 0.02 * std::fabs(n.x - 32);
    if (is_river(n.row) && (n.x < 6 || n.x > 58)) v -= 3;  // about to be carried off
    if (k == depth) return v;
    static constexpr int kActs[5] = {1, 0, 3, 4, 2};
    double best = -std::numeric_limits<double>::infinity();
    for (int b : kActs) best = std::max(best, search(n, b, k + 1, depth));
    return best;
  }

  double x_ = 32;
  int row_ = 9;
  uint32_t next_key_ = 1000;
  std::vector<Lane> lanes_;
  std::vector<Ghost> ghosts_;
};

}  // namespace leap_task

std::unique_ptr<Env> make_leap(const TaskInfo& info, const Knobs& k) {
  return std::make_unique<leap_task::Leap>(info, k);
}

}  // namespace laof::envs
