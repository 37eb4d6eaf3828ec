// heist (in the spirit of HEIST): a static maze with colour-coded keys, locked doors and a gem.
//
// Maze: 13 x 13 tiles of 4.6 units, perfect (one path between any two tiles). The gem is on the
// tile farthest from the start; 1..3 doors (blue, yellow, red) sit on the path to it, each key
// lies where it can be reached with the doors it opens still closed. Walking into a door with
// its key opens it (the key is used up). Reward: +10 for the gem (terminal, success).
// Agent: green square, half size 1.75, 1 unit per step, with corner assist.
// Distractors are static by default: coloured floor marks and wall tints. `distractors` adds
// drifting blobs over the maze (Floaters).
// Expert: BFS to the nearest key, then through the doors it can open, then to the gem.
#include <algorithm>
#include <array>
#include <cmath>

#include "envs/background.h"
#include "envs/floaters.h"
#include "envs/maze.h"
#include "envs/palette.h"
#include "envs/task_classes.h"

namespace laof::envs {
namespace heist_task {

constexpr int kTiles = 13;
constexpr double kTile = 4.6, kOrigin = 2.1, kHalf = 1.75, kSpeed = 1.0, kAssist = 1.8;
constexpr uint32_t kAgentKey = 1, kFloaterKey = 100;
const Rgb kKeyColors[3] = {palette::kBlue, palette::kYellow, palette::kRed};

class Heist final : public Env {
 public:
  Heist(const TaskInfo& info, const Knobs& k) : Env(info, k) {}

  Action expert_action() const override {
    const int here = maze_.index(maze_.tile_of(x_), maze_.tile_of(y_));
    std::vector<int> parent;
    const std::vector<int> dist = bfs(maze_, blocked_fn(), here, &parent);
    int goal = -1;
    auto consider = [&](int t) {
      if (t >= 0 && dist[static_cast<size_t>(t)] >= 0 &&
          (goal < 0 || dist[static_cast<size_t>(t)] < dist[static_cast<size_t>(goal)]))
        goal = t;
    };
    for (int c = 0; c < 3; ++c)
      if (key_tile_[static_cast<size_t>(c)] >= 0) consider(key_tile_[static_cast<size_t>(c)]);
    if (goal < 0) consider(gem_);
    if (goal < 0 || goal == here) {
      const double gx = maze_.center((goal < 0 ? here : goal) % kTiles);
      const double gy = maze_.center((goal < 0 ? here : goal) / kTiles);
      return Action::discrete(action_towards(x_, y_, gx, gy, 0.9));
    }
    int next = goal;
    while (parent[static_cast<size_t>(next)] >= 0 && parent[static_cast<size_t>(next)] != here)
      next = parent[static_cast<size_t>(next)];
    return Action::discrete(
        action_towards(x_, y_, maze_.center(next % kTiles), maze_.center(next / kTiles), 1.2));
  }

 protected:
  void task_reset(nn::CounterRng& layout) override {
    maze_ = carve_maze(kTiles, kTile, kOrigin, layout);
    std::vector<int> cells;
    for (int i : maze_.floor_tiles())
      if ((i % kTiles) % 2 == 1 && (i / kTiles) % 2 == 1) cells.push_back(i);
    const int start = cells[layout.uniform_index(cells.size())];
    x_ = maze_.center(start % kTiles);
    y_ = maze_.center(start / kTiles);
    std::vector<int> parent;
    const std::vector<int> dist = bfs(maze_, nullptr, start, &parent);
    gem_ = start;
    for (int i : cells)
      if (dist[static_cast<size_t>(i)] > dist[static_cast<size_t>(gem_)]) gem_ = i;
    std::vector<int> path;  // start .. gem
    for (int t = gem_; t >= 0; t = parent[static_cast<size_t>(t)]) path.push_back(t);
    std::reverse(path.begin(), path.end());
    lock_tile_.fill(-1);
    key_tile_.fill(-1);
    has_key_.fill(0);
    const int locks = 1 + static_cast<int>(layout.uniform_index(3));
    const int len = static_cast<int>(path.size());
    for (int l = 0; l < locks && len > 6; ++l) {
      // Doors in order along the path: door l at fraction (l + 1) / (locks + 1).
      int at = std::clamp((l + 1) * len / (locks + 1), 2, len - 3);
      while (at < len - 3 && (path[static_cast<size_t>(at)] % kTiles) % 2 == 1 &&
             (path[static_cast<size_t>(at)] / kTiles) % 2 == 1)
        ++at;  // prefer corridor tiles between cells
      bool used = false;
      for (int q = 0; q < l; ++q)
        used |= lock_tile_[static_cast<size_t>(q)] == path[static_cast<size_t>(at)];
      if (used) continue;
      lock_tile_[static_cast<size_t>(l)] = path[static_cast<size_t>(at)];
    }
    // Key l: reachable with doors l.. closed (doors before l are open by then).
    for (int l = 0; l < 3; ++l) {
      if (lock_tile_[static_cast<size_t>(l)] < 0) continue;
      const Blocked closed = [&](int c, int r) {
        const int i = maze_.index(c, r);
        for (int q = l; q < 3; ++q)
          if (lock_tile_[static_cast<size_t>(q)] == i) return true;
        return false;
      };
      const std::vector<int> reach = bfs(maze_, closed, start);
      std::vector<int> options;
      for (int i : maze_.floor_tiles()) {
        if (reach[static_cast<size_t>(i)] < 2 || i == gem_) continue;
        bool taken = false;
        for (int q = 0; q < 3; ++q)
          taken |=
              key_tile_[static_cast<size_t>(q)] == i || lock_tile_[static_cast<size_t>(q)] == i;
        if (!taken) options.push_back(i);
      }
      if (options.empty()) {
        lock_tile_[static_cast<size_t>(l)] = -1;  // no room for its key: no door
        continue;
      }
      key_tile_[static_cast<size_t>(l)] = options[layout.uniform_index(options.size())];
    }
    // Static distractors: floor marks.
    marks_.clear();
    const std::vector<int> floor = maze_.floor_tiles();
    const Rgb mark_colors[4] = {{120, 60, 60}, {70, 70, 120}, {110, 90, 60}, {100, 60, 110}};
    for (int m = 0; m < 12; ++m) {
      Mark mk;
      mk.tile = floor[layout.uniform_index(floor.size())];
      mk.color = jitter(mark_colors[layout.uniform_index(4)], 9 + m % 4);
      mk.dx = static_cast<float>(0.5 + (kTile - 2.5) * layout.uniform());
      mk.dy = static_cast<float>(0.5 + (kTile - 2.5) * layout.uniform());
      marks_.push_back(mk);
    }
    floaters_.reset(
        knobs_.distractors, knobs_.distractor_speed,
        {jitter({150, 150, 160}, 13), jitter({180, 120, 140}, 14), jitter({120, 140, 190}, 15)},
        distractor_rng());
    mark_static_dirty();
  }

  Outcome task_step(const Action& a) override {
    Outcome o;
    const Direction& d = kDirections[static_cast<size_t>(a.index)];
    move_box(maze_, blocked_fn(), x_, y_, kHalf, kSpeed * d.dx, kSpeed * d.dy, kAssist);
    // Doors the box touches and has the key for open.
    for (int l = 0; l < 3; ++l) {
      const int t = lock_tile_[static_cast<size_t>(l)];
      if (t < 0 || !has_key_[static_cast<size_t>(l)]) continue;
      const double cx = maze_.center(t % kTiles), cy = maze_.center(t / kTiles);
      if (std::fabs(cx - x_) < kTile / 2 + kHalf + 0.01 &&
          std::fabs(cy - y_) < kTile / 2 + kHalf + 0.01) {
        lock_tile_[static_cast<size_t>(l)] = -1;
        has_key_[static_cast<size_t>(l)] = 0;
        mark_static_dirty();
      }
    }
    const int here = maze_.index(maze_.tile_of(x_), maze_.tile_of(y_));
    for (int l = 0; l < 3; ++l)
      if (key_tile_[static_cast<size_t>(l)] == here) {
        key_tile_[static_cast<size_t>(l)] = -1;
        has_key_[static_cast<size_t>(l)] = 1;
        mark_static_dirty();
      }
    if (here == gem_ && std::fabs(maze_.center(gem_ % kTiles) - x_) < 1.6 &&
        std::fabs(maze_.center(gem_ / kTiles) - y_) < 1.6) {
      o.reward = 10;
      o.terminal = true;
      o.success = true;
    }
    floaters_.step(distractor_rng());
    return o;
  }

  void build_static(Scene& s) const override {
    const Rgb wall = jitter({105, 95, 85}, 4), top = jitter({135, 125, 110}, 5);
    s.begin(2, 0, 0);
    const auto t = static_cast<float>(kTile);
    auto x0 = [&](int c) { return static_cast<float>(kOrigin + kTile * c); };
    for (const Mark& m : marks_) {
      const float x = x0(m.tile % kTiles), y = x0(m.tile / kTiles);
      s.rect(x + m.dx, y + m.dy, x + m.dx + 1.5f, y + m.dy + 1.5f, m.color);
    }
    for (int r = 0; r < kTiles; ++r)
      for (int c = 0; c < kTiles; ++c)
        if (maze_.is_wall(c, r)) {
          s.rect(x0(c), x0(r), x0(c) + t, x0(r) + t, wall);
          s.rect(x0(c), x0(r), x0(c) + t, x0(r) + 1, top);
        }
    const auto o = static_cast<float>(kOrigin), e = static_cast<float>(kOrigin + kTiles * kTile);
    s.rect(0, 0, 64, o, wall);
    s.rect(0, e, 64, 64, wall);
    s.rect(0, 0, o, 64, wall);
    s.rect(e, 0, 64, 64, wall);
    for (int l = 0; l < 3; ++l) {
      const Rgb col = jitter(kKeyColors[l], 10 + l);
      if (const int d = lock_tile_[static_cast<size_t>(l)]; d >= 0) {
        const float x = x0(d % kTiles), y = x0(d / kTiles);
        s.rect(x, y, x + t, y + t, col);
        s.rect(x + 0.38f * t, y + 0.28f * t, x + 0.62f * t, y + 0.72f * t, palette::kBlack);
      }
      if (const int k = key_tile_[static_cast<size_t>(l)]; k >= 0) {
        const float x = x0(k % kTiles), y = x0(k / kTiles);
        s.circle(x + 0.35f * t, y + 0.5f * t, 0.22f * t, col);
        s.rect(x + 0.45f * t, y + 0.4f * t, x + 0.88f * t, y + 0.6f * t, col);
      }
    }
    const float gx = x0(gem_ % kTiles) + t / 2, gy = x0(gem_ / kTiles) + t / 2;
    s.poly({gx, gy - 2.0f, gx + 1.8f, gy, gx, gy + 2.0f, gx - 1.8f, gy},
           jitter(palette::kCyan, 12));
    s.rect(gx - 0.4f, gy - 0.6f, gx + 0.4f, gy + 0.2f, palette::kWhite);
  }

  void build_scene(Scene& s) const override {
    floaters_.draw(s, kFloaterKey);
    s.begin(kAgentKey, x_, y_, true);
    s.rect(-1.75f, -1.75f, 1.75f, 1.75f, palette::kHeistAgent);
    s.rect(-1.2f, -1.0f, 1.2f, -0.2f, {20, 60, 30});
  }

  std::vector<cv::Mat> make_backgrounds(nn::CounterRng& rng) const override {
    return {tile_checker(render_size(), jitter({40, 36, 34}, 7), jitter({52, 47, 44}, 8), 26, rng),
            tile_stripes(render_size(), jitter({38, 35, 40}, 7), jitter({55, 50, 52}, 8), 6, rng)};
  }

 private:
  struct Mark {
    int tile;
    Rgb color;
    float dx, dy;
  };

  Blocked blocked_fn() const {
    return [this](int c, int r) {
      const int i = maze_.index(c, r);
      for (int l = 0; l < 3; ++l)
        if (lock_tile_[static_cast<size_t>(l)] == i && !has_key_[static_cast<size_t>(l)])
          return true;
      return false;
    };
  }

  Maze maze_;
  double x_ = 0, y_ = 0;
  int gem_ = 0;
  std::array<int, 3> lock_tile_{}, key_tile_{};
  std::array<uint8_t, 3> has_key_{};
  std::vector<Mark> marks_;
  Floaters floaters_;
};

}  // namespace heist_task

std::unique_ptr<Env> make_heist(const TaskInfo& info, const Knobs& k) {
  return std::make_unique<heist_task::Heist>(info, k);
}

}  // namespace laof::envs
