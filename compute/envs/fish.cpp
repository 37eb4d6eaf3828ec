// fish (in the spirit of BIGFISH): the agent fish eats smaller fish and dies on bigger ones.
//
// Agent: green fish, starts at the centre with size 2.5 (half length, world units), moves
// 1.5 units per step in the action's direction (diagonals normalised), stays in the world.
// Other fish (`distractors`, default 8): cross the screen horizontally at (0.25..1.15) *
// distractor_speed units per step, sizes 0.4..1.7 x the agent's size at their spawn; a fish
// that leaves is replaced by a new one entering from a random side.
// Touching a fish (overlapping ellipses): smaller -> eaten, reward +1, agent grows by 0.25;
// equal or bigger -> the agent dies (terminal). Size 6.5 -> reward +10, terminal (success).
// Expert: scores each action by the danger of bigger fish along a 6-step straight-line
// look-ahead and the distance to the nearest edible fish.
#include <cmath>
#include <limits>

#include "envs/background.h"
#include "envs/palette.h"
#include "envs/task_classes.h"

namespace laof::envs {
namespace fish_task {

constexpr double kAgentSpeed = 1.5;
constexpr double kStartSize = 2.5, kGrowth = 0.25, kWinSize = 6.5;
constexpr uint32_t kAgentKey = 1;

const Rgb kFishColors[] = {palette::kRed, palette::kOrange, palette::kYellow, palette::kPink,
                           palette::kPurple};

class Fish final : public Env {
 public:
  Fish(const TaskInfo& info, const Knobs& k) : Env(info, k) {}

  Action expert_action() const override {
    // Nearest edible fish (by distance now).
    const Other* target = nullptr;
    double best_d = std::numeric_limits<double>::infinity();
    for (const Other& f : fish_) {
      if (f.size >= size_ || !on_screen(f)) continue;
      const double d = std::hypot(f.x - x_, f.y - y_);
      if (d < best_d) best_d = d, target = &f;
    }
    int best = 0;
    double best_score = -std::numeric_limits<double>::infinity();
    for (int a = 0; a < kNumDiscreteActions; ++a) {
      double nx = x_, ny = y_;
      double score = 0;
      for (int k = 1; k <= 6; ++k) {
        move(nx, ny, a);
        for (const Other& f : fish_) {
          if (f.size < size_) continue;
          const double d = overlap_distance(nx, ny, size_, f.x + k * f.vx, f.y, f.size);
          if (d < 1.7) score -= (1.7 - d) * 100.0 / k;
        }
        if (k == 1) {
          if (target != nullptr)
            score -= std::hypot(target->x + 2 * target->vx - nx, target->y - ny);
          score -= 0.03 * std::fabs(ny - 32);
        }
      }
      if (score > best_score) best_score = score, best = a;
    }
    return Action::discrete(best);
  }

 protected:
  struct Other {
    uint32_t key;
    double x, y, vx, size;
    Rgb color;
  };

  void task_reset(nn::CounterRng& layout) override {
    x_ = 32;
    y_ = 32;
    size_ = kStartSize;
    facing_ = 1;
    next_key_ = 1000;
    fish_.clear();
    ghosts_.clear();
    for (int i = 0; i < knobs_.distractors; ++i) {
      Other f = spawn(layout);
      for (int tries = 0; tries < 30; ++tries) {  // no big fish near the start
        f.x = 64 * layout.uniform();
        if (f.size < size_ || std::hypot(f.x - x_, f.y - y_) > 16) break;
        f.y = 3 + 58 * layout.uniform();
      }
      if (f.size >= size_ && std::hypot(f.x - x_, f.y - y_) <= 16) f.size = 0.6 * size_;
      fish_.push_back(f);
    }
  }

  Outcome task_step(const Action& a) override {
    ghosts_.clear();
    Outcome o;
    const int dx = kDirections[static_cast<size_t>(a.index)].dx;
    if (dx != 0) facing_ = dx;
    move(x_, y_, a.index);
    nn::CounterRng& rng = dynamics_rng();
    for (size_t i = 0; i < fish_.size(); ++i) {
      Other& f = fish_[i];
      f.x += f.vx;
      const bool gone = f.vx > 0 ? f.x > 64 + 2 * f.size + 6 : f.x < -2 * f.size - 6;
      if (gone) {
        ghosts_.push_back({f.key, f.x, f.y, 0});
        f = spawn(rng);
        continue;
      }
      if (overlap_distance(x_, y_, size_, f.x, f.y, f.size) < 1.0) {
        if (f.size < size_) {
          o.reward += 1;
          size_ += kGrowth;
          ghosts_.push_back({f.key, f.x, f.y, 0});
          f = spawn(rng);
        } else {
          o.terminal = true;  // eaten
        }
      }
    }
    if (!o.terminal && size_ >= kWinSize) {
      o.reward += 10;
      o.terminal = true;
      o.success = true;
    }
    return o;
  }

  void build_scene(Scene& s) const override {
    for (const Other& f : fish_)
      draw_fish(s, f.key, f.x, f.y, f.size, f.vx > 0 ? 1 : -1, f.color, palette::kBlack, false);
    draw_fish(s, kAgentKey, x_, y_, size_, facing_, palette::kFishAgent, palette::kBlack, true);
    for (const Ghost& g : ghosts_) s.ghost(g.key, g.x, g.y);
  }

  std::vector<cv::Mat> make_backgrounds(nn::CounterRng& rng) const override {
    std::vector<cv::Mat> tiles;
    const Rgb deep = jitter({15, 35, 95}, 0), light = jitter({35, 75, 150}, 1);
    for (int i = 0; i < 2; ++i) {
      cv::Mat t = tile_waves(render_size(), deep, light, 3 + i, rng);
      add_dots(t, jitter({120, 170, 230}, 2), 10, 0.8, rng);
      tiles.push_back(t);
    }
    return tiles;
  }

 private:
  static void move(double& x, double& y, int a) {
    const Direction& d = kDirections[static_cast<size_t>(a)];
    const double n = (d.dx != 0 && d.dy != 0) ? kAgentSpeed / std::sqrt(2.0) : kAgentSpeed;
    x = std::clamp(x + n * d.dx, 2.0, 62.0);
    y = std::clamp(y + n * d.dy, 2.0, 62.0);
  }

  // < 1 when the two fish bodies overlap (ellipses of semi-axes (s, 0.6 s)).
  static double overlap_distance(double x0, double y0, double s0, double x1, double y1, double s1) {
    const double ax = 0.85 * (s0 + s1), ay = 0.5 * (s0 + s1);
    return std::sqrt((x1 - x0) * (x1 - x0) / (ax * ax) + (y1 - y0) * (y1 - y0) / (ay * ay));
  }

  static bool on_screen(const Other& f) { return f.x > 0 && f.x < 64; }

  Other spawn(nn::CounterRng& rng) {
    Other f;
    f.key = next_key_++;
    const bool from_left = rng.uniform() < 0.5;
    f.size = std::clamp(size_ * (0.4 + 1.3 * rng.uniform()), 1.2, 9.0);
    f.y = 3 + 58 * rng.uniform();
    const double speed = (0.25 + 0.9 * rng.uniform()) * knobs_.distractor_speed;
    f.vx = from_left ? speed : -speed;
    f.x = from_left ? -1.5 * f.size - 1 : 65 + 1.5 * f.size;
    const int c = static_cast<int>(rng.uniform_index(std::size(kFishColors)));
    f.color = jitter(kFishColors[c], 3 + c);
    return f;
  }

  // A unit fish facing +x, scaled by (facing * size, size): turning and growing are pose
  // changes, so the flow describes them.
  static void draw_fish(Scene& s, uint32_t key, double x, double y, double size, int facing,
                        Rgb body, Rgb eye, bool agent) {
    s.begin_scaled(key, x, y, facing * size, size, agent);
    s.poly({-0.7f, 0, -1.45f, -0.6f, -1.45f, 0.6f}, body);
    s.ellipse(0, 0, 1, 0.6f, body);
    s.circle(0.5f, -0.15f, std::max(0.6f / static_cast<float>(size), 0.16f), eye);
  }

  double x_ = 32, y_ = 32, size_ = kStartSize;
  int facing_ = 1;
  uint32_t next_key_ = 1000;
  std::vector<Other> fish_;
  std::vector<Ghost> ghosts_;
};

}  // namespace fish_task

std::unique_ptr<Env> make_fish(const TaskInfo& info, const Knobs& k) {
  return std::make_unique<fish_task::Fish>(info, k);
}

}  // namespace laof::envs
