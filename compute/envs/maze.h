#pragma once
// Tile mazes for chase and heist: generation, box movement with collisions, and BFS.
//
// The maze is n x n tiles of `tile` world units starting at (origin, origin). Tiles at odd
// (col, row) are cells; the walls between them are carved by a depth-first search (a perfect
// maze: one path between any two tiles), braid() then opens dead ends to make loops.
#include <cstdint>
#include <functional>
#include <vector>

#include "nn/rng.h"

namespace laof::envs {

struct Maze {
  int n = 15;
  double tile = 4, origin = 2;
  std::vector<uint8_t> wall;  // n * n, 1 = wall

  bool inside(int c, int r) const { return c >= 0 && r >= 0 && c < n && r < n; }
  bool is_wall(int c, int r) const { return !inside(c, r) || wall[static_cast<size_t>(r * n + c)]; }
  int index(int c, int r) const { return r * n + c; }
  double center(int c) const { return origin + tile * (c + 0.5); }
  int tile_of(double x) const;  // may be outside 0..n-1
  std::vector<int> floor_tiles() const;
};

Maze carve_maze(int n, double tile, double origin, nn::CounterRng& rng);
// Opens a wall next to each dead end with probability p.
void braid(Maze& m, double p, nn::CounterRng& rng);

// Which tiles block movement (walls always do; the predicate may add closed doors).
using Blocked = std::function<bool(int c, int r)>;

// Moves an axis-aligned box of half size h centred at (x, y) by (dx, dy), first along x then
// along y, stopping at blocked tiles. When a move along one axis is blocked and the box is
// within `assist` units of the centre line of a free lane in that direction, it is nudged
// towards that centre line instead (corner assist), by at most the blocked move's length.
void move_box(const Maze& m, const Blocked& blocked, double& x, double& y, double h, double dx,
              double dy, double assist);

// BFS distances in tiles from `start` over tiles that are not blocked (-1: unreachable).
// `parent` (optional) receives each tile's predecessor.
std::vector<int> bfs(const Maze& m, const Blocked& blocked, int start,
                     std::vector<int>* parent = nullptr);

// The 8-direction action (tasks.h) that best heads from (x, y) to (tx, ty): each axis moves
// when its offset exceeds `dead` units.
int action_towards(double x, double y, double tx, double ty, double dead);

}  // namespace laof::envs
