// chase (in the spirit of CHASER): collect the orbs of a maze while enemies wander it.
//
// Maze: 13 x 13 tiles of 4.6 units (braided: loops), walls teal. Orbs (green dots) on 45 % of
// the floor tiles; each is +1, all of them +10 and the end (success). Agent: purple disc of
// half size 1.75, 1 unit per step, with corner assist. Enemies (`distractors`, default 3):
// red/orange discs moving tile to tile at 0.5 * distractor_speed units per step, turning at
// random at junctions (no U-turns except in dead ends); touching one ends the episode.
// Orbs and walls are the static layer (an orb that is collected just disappears: zero flow).
// Expert: BFS to the nearest orb avoiding the enemies' tiles and their neighbours; flees
// (maximises the distance to the nearest enemy) when none is reachable.
#include <cmath>
#include <limits>

#include "envs/background.h"
#include "envs/maze.h"
#include "envs/palette.h"
#include "envs/task_classes.h"

namespace laof::envs {
namespace chase_task {

constexpr int kTiles = 13;
constexpr double kTile = 4.6, kOrigin = 2.1, kHalf = 1.75, kSpeed = 1.0, kAssist = 1.8;
constexpr uint32_t kAgentKey = 1, kEnemyKey = 100;

class Chase final : public Env {
 public:
  Chase(const TaskInfo& info, const Knobs& k) : Env(info, k) {}

  Action expert_action() const override {
    const int here = maze_.index(maze_.tile_of(x_), maze_.tile_of(y_));
    std::vector<uint8_t> danger(static_cast<size_t>(kTiles * kTiles), 0);
    const int dc[5] = {0, 1, -1, 0, 0}, dr[5] = {0, 0, 0, 1, -1};
    for (const Enemy& e : enemies_)
      for (int t : {e.from, e.to})
        for (int d = 0; d < 5; ++d) {
          const int c = t % kTiles + dc[d], r = t / kTiles + dr[d];
          if (maze_.inside(c, r)) danger[static_cast<size_t>(maze_.index(c, r))] = 1;
        }
    const Blocked avoid = [&](int c, int r) {
      const int i = maze_.index(c, r);
      return i != here && danger[static_cast<size_t>(i)] != 0;
    };
    std::vector<int> parent;
    const std::vector<int> dist = bfs(maze_, avoid, here, &parent);
    int goal = -1;
    for (int i = 0; i < kTiles * kTiles; ++i)
      if (orb_[static_cast<size_t>(i)] && dist[static_cast<size_t>(i)] >= 0 &&
          (goal < 0 || dist[static_cast<size_t>(i)] < dist[static_cast<size_t>(goal)]))
        goal = i;
    const double enemy_d = nearest_enemy(x_, y_);
    if (goal >= 0 && (enemy_d > 6 || !danger[static_cast<size_t>(here)])) {
      int next = goal;
      while (parent[static_cast<size_t>(next)] >= 0 && parent[static_cast<size_t>(next)] != here)
        next = parent[static_cast<size_t>(next)];
      // goal == here: the orb is in this tile but not reached yet; head for its centre.
      return Action::discrete(
          action_towards(x_, y_, maze_.center(next % kTiles), maze_.center(next / kTiles), 1.2));
    }
    // Flee: the move that ends farthest from the nearest enemy.
    int best = 0;
    double best_d = -1;
    for (int a = 0; a < kNumDiscreteActions; ++a) {
      double nx = x_, ny = y_;
      step_agent(nx, ny, a);
      const double d = nearest_enemy(nx, ny);
      if (d > best_d + 1e-9) best_d = d, best = a;
    }
    return Action::discrete(best);
  }

 protected:
  struct Enemy {
    int from, to;     // tiles
    double progress;  // 0..1 along from -> to
    Rgb color;
  };

  void task_reset(nn::CounterRng& layout) override {
    maze_ = carve_maze(kTiles, kTile, kOrigin, layout);
    braid(maze_, 0.7, layout);
    const std::vector<int> floor = maze_.floor_tiles();
    // Agent on a random cell tile.
    std::vector<int> cells;
    for (int i : floor)
      if ((i % kTiles) % 2 == 1 && (i / kTiles) % 2 == 1) cells.push_back(i);
    const int start = cells[layout.uniform_index(cells.size())];
    x_ = maze_.center(start % kTiles);
    y_ = maze_.center(start / kTiles);
    const std::vector<int> dist = bfs(maze_, nullptr, start);
    orb_.assign(static_cast<size_t>(kTiles * kTiles), 0);
    orbs_left_ = 0;
    for (int i : floor)
      if (i != start && layout.uniform() < 0.45) orb_[static_cast<size_t>(i)] = 1, ++orbs_left_;
    if (orbs_left_ == 0) {
      orb_[static_cast<size_t>(floor[0] == start ? floor[1] : floor[0])] = 1;
      orbs_left_ = 1;
    }
    std::vector<int> far;
    for (int i : cells)
      if (dist[static_cast<size_t>(i)] >= 10) far.push_back(i);
    if (far.empty()) far = cells;
    enemies_.clear();
    nn::CounterRng& rng = distractor_rng();
    for (int e = 0; e < knobs_.distractors; ++e) {
      Enemy en;
      en.from = en.to = far[rng.uniform_index(far.size())];
      en.progress = 1;
      en.color = jitter(e % 2 ? palette::kOrange : palette::kRed, e % 2);
      enemies_.push_back(en);
    }
    mark_static_dirty();
  }

  Outcome task_step(const Action& a) override {
    Outcome o;
    step_agent(x_, y_, a.index);
    nn::CounterRng& rng = distractor_rng();
    const double speed = 0.5 * knobs_.distractor_speed / kTile;  // progress per step
    for (Enemy& e : enemies_) {
      e.progress += speed;
      while (e.progress >= 1 && speed > 0) {
        e.progress -= 1;
        const int prev = e.from;
        e.from = e.to;
        e.to = next_tile(e.from, prev, rng);
        if (e.to == e.from) e.progress = 0;
      }
    }
    const int c = maze_.tile_of(x_), r = maze_.tile_of(y_);
    if (maze_.inside(c, r) && orb_[static_cast<size_t>(maze_.index(c, r))] &&
        std::fabs(maze_.center(c) - x_) < 1.6 && std::fabs(maze_.center(r) - y_) < 1.6) {
      orb_[static_cast<size_t>(maze_.index(c, r))] = 0;
      --orbs_left_;
      o.reward += 1;
      mark_static_dirty();
    }
    if (nearest_enemy(x_, y_) < 3.0) {
      o.terminal = true;
    } else if (orbs_left_ == 0) {
      o.reward += 10;
      o.terminal = true;
      o.success = true;
    }
    return o;
  }

  void build_static(Scene& s) const override {
    const Rgb wall = jitter({25, 95, 105}, 4), edge = jitter({40, 130, 140}, 5);
    const Rgb orb = jitter(palette::kGreen, 6);
    s.begin(2, 0, 0);
    for (int r = 0; r < kTiles; ++r)
      for (int c = 0; c < kTiles; ++c) {
        const auto x0 = static_cast<float>(kOrigin + kTile * c),
                   y0 = static_cast<float>(kOrigin + kTile * r);
        const auto t = static_cast<float>(kTile);
        if (maze_.is_wall(c, r)) {
          s.rect(x0, y0, x0 + t, y0 + t, wall);
          s.rect(x0 + 1, y0 + 1, x0 + t - 1, y0 + t - 1, edge);
        } else if (orb_[static_cast<size_t>(maze_.index(c, r))]) {
          s.circle(x0 + t / 2, y0 + t / 2, 0.8f, orb);
        }
      }
    // Outer frame (the margin around the maze).
    const auto o = static_cast<float>(kOrigin), e = static_cast<float>(kOrigin + kTiles * kTile);
    s.rect(0, 0, 64, o, wall);
    s.rect(0, e, 64, 64, wall);
    s.rect(0, 0, o, 64, wall);
    s.rect(e, 0, 64, 64, wall);
  }

  void build_scene(Scene& s) const override {
    for (size_t i = 0; i < enemies_.size(); ++i) {
      const Enemy& e = enemies_[i];
      double ex = 0, ey = 0;
      enemy_pos(e, ex, ey);
      s.begin(kEnemyKey + static_cast<uint32_t>(i), ex, ey);
      s.circle(0, 0, 1.8f, e.color);
      s.rect(-1.2f, -0.8f, -0.2f, 0.2f, palette::kBlack);
      s.rect(0.2f, -0.8f, 1.2f, 0.2f, palette::kBlack);
    }
    s.begin(kAgentKey, x_, y_, true);
    s.circle(0, 0, 1.8f, palette::kChaseAgent);
    s.rect(-0.5f, -0.5f, 0.5f, 0.5f, palette::kWhite);
  }

  std::vector<cv::Mat> make_backgrounds(nn::CounterRng& rng) const override {
    return {tile_checker(render_size(), jitter({18, 18, 24}, 7), jitter({34, 32, 40}, 8), 14, rng),
            tile_noise(render_size(), jitter({15, 20, 25}, 7), jitter({45, 40, 35}, 8), rng)};
  }

 private:
  void step_agent(double& x, double& y, int a) const {
    const Direction& d = kDirections[static_cast<size_t>(a)];
    move_box(maze_, nullptr, x, y, kHalf, kSpeed * d.dx, kSpeed * d.dy, kAssist);
  }

  void enemy_pos(const Enemy& e, double& x, double& y) const {
    const double p = std::min(1.0, e.progress);
    x = maze_.center(e.from % kTiles) * (1 - p) + maze_.center(e.to % kTiles) * p;
    y = maze_.center(e.from / kTiles) * (1 - p) + maze_.center(e.to / kTiles) * p;
  }

  double nearest_enemy(double x, double y) const {
    double best = std::numeric_limits<double>::infinity();
    for (const Enemy& e : enemies_) {
      double ex = 0, ey = 0;
      enemy_pos(e, ex, ey);
      best = std::min(best, std::max(std::fabs(ex - x), std::fabs(ey - y)));
    }
    return best;
  }

  int next_tile(int from, int prev, nn::CounterRng& rng) const {
    const int c = from % kTiles, r = from / kTiles;
    const int dc[4] = {1, -1, 0, 0}, dr[4] = {0, 0, 1, -1};
    int opts[4], k = 0;
    for (int d = 0; d < 4; ++d)
      if (!maze_.is_wall(c + dc[d], r + dr[d]) && maze_.index(c + dc[d], r + dr[d]) != prev)
        opts[k++] = maze_.index(c + dc[d], r + dr[d]);
    if (k == 0) return prev == from ? from : prev;
    return opts[rng.uniform_index(static_cast<uint64_t>(k))];
  }

  Maze maze_;
  double x_ = 0, y_ = 0;
  std::vector<uint8_t> orb_;
  int orbs_left_ = 0;
  std::vector<Enemy> enemies_;
};

}  // namespace chase_task

std::unique_ptr<Env> make_chase(const TaskInfo& info, const Knobs& k) {
  return std::make_unique<chase_task::Chase>(info, k);
}

}  // namespace laof::envs
