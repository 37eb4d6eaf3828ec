#include "envs/maze.h"

#include <cmath>
#include <deque>

#include "envs/tasks.h"

namespace laof::envs {

int Maze::tile_of(double x) const {
  return static_cast<int>(std::floor((x - origin) / tile));
}

std::vector<int> Maze::floor_tiles() const {
  std::vector<int> v;
  for (int i = 0; i < n * n; ++i)
    if (!wall[static_cast<size_t>(i)]) v.push_back(i);
  return v;
}

Maze carve_maze(int n, double tile, double origin, nn::CounterRng& rng) {
  Maze m;
  m.n = n;
  m.tile = tile;
  m.origin = origin;
  m.wall.assign(static_cast<size_t>(n * n), 1);
  const int cells = (n - 1) / 2;
  std::vector<uint8_t> seen(static_cast<size_t>(cells * cells), 0);
  std::vector<int> stack;
  const int start = static_cast<int>(rng.uniform_index(static_cast<uint64_t>(cells * cells)));
  stack.push_back(start);
  seen[static_cast<size_t>(start)] = 1;
  m.wall[static_cast<size_t>(m.index(2 * (start % cells) + 1, 2 * (start / cells) + 1))] = 0;
  const int dc[4] = {1, -1, 0, 0}, dr[4] = {0, 0, 1, -1};
  while (!stack.empty()) {
    const int cur = stack.back();
    const int cc = cur % cells, cr = cur / cells;
    int options[4], k = 0;
    for (int d = 0; d < 4; ++d) {
      const int nc = cc + dc[d], nr = cr + dr[d];
      if (nc < 0 || nr < 0 || nc >= cells || nr >= cells) continue;
      if (!seen[static_cast<size_t>(nr * cells + nc)]) options[k++] = d;
    }
    if (k == 0) {
      stack.pop_back();
      continue;
    }
    const int d = options[rng.uniform_index(static_cast<uint64_t>(k))];
    const int nc = cc + dc[d], nr = cr + dr[d];
    seen[static_cast<size_t>(nr * cells + nc)] = 1;
    m.wall[static_cast<size_t>(m.index(2 * cc + 1 + dc[d], 2 * cr + 1 + dr[d]))] = 0;
    m.wall[static_cast<size_t>(m.index(2 * nc + 1, 2 * nr + 1))] = 0;
    stack.push_back(nr * cells + nc);
  }
  return m;
}

void braid(Maze& m, double p, nn::CounterRng& rng) {
  const int dc[4] = {1, -1, 0, 0}, dr[4] = {0, 0, 1, -1};
  for (int r = 1; r < m.n; r += 2)
    for (int c = 1; c < m.n; c += 2) {
      int open = 0;
      for (int d = 0; d < 4; ++d) open += !m.is_wall(c + dc[d], r + dr[d]);
      if (open != 1 || rng.uniform() >= p) continue;
      int options[4], k = 0;
      for (int d = 0; d < 4; ++d) {
        const int wc = c + dc[d], wr = r + dr[d];
        if (m.is_wall(wc, wr) && m.inside(c + 2 * dc[d], r + 2 * dr[d]) && wc > 0 && wr > 0 &&
            wc < m.n - 1 && wr < m.n - 1)
          options[k++] = d;
      }
      if (k == 0) continue;
      const int d = options[rng.uniform_index(static_cast<uint64_t>(k))];
      m.wall[static_cast<size_t>(m.index(c + dc[d], r + dr[d]))] = 0;
    }
}

namespace {

// Whether the box [x0, x1) x [y0, y1) overlaps a blocked tile.
bool hits(const Maze& m, const Blocked& blocked, double x0, double y0, double x1, double y1) {
  const int c0 = m.tile_of(x0), c1 = m.tile_of(x1 - 1e-9);
  const int r0 = m.tile_of(y0), r1 = m.tile_of(y1 - 1e-9);
  for (int r = r0; r <= r1; ++r)
    for (int c = c0; c <= c1; ++c)
      if (m.is_wall(c, r) || (blocked && blocked(c, r))) return true;
  return false;
}

// Moves the box along one axis (axis 0: x) by d; returns the distance actually moved.
double move_axis(const Maze& m, const Blocked& blocked, double& x, double& y, double h, double d,
                 int axis) {
  if (d == 0) return 0;
  double& p = axis == 0 ? x : y;
  const double start = p;
  // Step in small increments so thin walls are never skipped (|d| < tile always).
  const int steps = static_cast<int>(std::ceil(std::fabs(d) / 0.25));
  const double inc = d / steps;
  for (int i = 0; i < steps; ++i) {
    const double np = p + inc;
    const double nx = axis == 0 ? np : x, ny = axis == 0 ? y : np;
    if (hits(m, blocked, nx - h, ny - h, nx + h, ny + h)) {
      // Snap to the tile boundary.
      const double edge = inc > 0 ? m.origin + m.tile * (m.tile_of(np + h - 1e-9)) - h - 1e-6
                                  : m.origin + m.tile * (m.tile_of(np - h) + 1) + h + 1e-6;
      if ((inc > 0 && edge > p) || (inc < 0 && edge < p)) p = edge;
      break;
    }
    p = np;
  }
  return std::fabs(p - start);
}

void assist_axis(const Maze& m, const Blocked& blocked, double& x, double& y, double h, double d,
                 int axis, double moved, double assist) {
  if (d == 0 || moved >= 0.5 * std::fabs(d)) return;
  // The box wants to move along `axis`; look at the lane centre on the other axis.
  double& q = axis == 0 ? y : x;
  const int lane = m.tile_of(q);
  const double centre = m.center(lane), off = centre - q;
  if (std::fabs(off) > assist || std::fabs(off) < 1e-9) return;
  const int ahead = m.tile_of((axis == 0 ? x : y) + (d > 0 ? h + 0.5 : -h - 0.5));
  const int c = axis == 0 ? ahead : lane, r = axis == 0 ? lane : ahead;
  if (m.is_wall(c, r) || (blocked && blocked(c, r))) return;
  const double step = std::copysign(std::min(std::fabs(off), std::fabs(d) - moved), off);
  move_axis(m, blocked, x, y, h, step, axis == 0 ? 1 : 0);
}

}  // namespace

void move_box(const Maze& m, const Blocked& blocked, double& x, double& y, double h, double dx,
              double dy, double assist) {
  const double mx = move_axis(m, blocked, x, y, h, dx, 0);
  assist_axis(m, blocked, x, y, h, dx, 0, mx, assist);
  const double my = move_axis(m, blocked, x, y, h, dy, 1);
  assist_axis(m, blocked, x, y, h, dy, 1, my, assist);
}

std::vector<int> bfs(const Maze& m, const Blocked& blocked, int start, std::vector<int>* parent) {
  std::vector<int> dist(static_cast<size_t>(m.n * m.n), -1);
  if (parent) parent->assign(static_cast<size_t>(m.n * m.n), -1);
  if (start < 0 || start >= m.n * m.n) return dist;
  std::deque<int> q{start};
  dist[static_cast<size_t>(start)] = 0;
  const int dc[4] = {1, -1, 0, 0}, dr[4] = {0, 0, 1, -1};
  while (!q.empty()) {
    const int cur = q.front();
    q.pop_front();
    const int c = cur % m.n, r = cur / m.n;
    for (int d = 0; d < 4; ++d) {
      const int nc = c + dc[d], nr = r + dr[d];
      if (m.is_wall(nc, nr) || (blocked && blocked(nc, nr))) continue;
      const int ni = m.index(nc, nr);
      if (dist[static_cast<size_t>(ni)] >= 0) continue;
      dist[static_cast<size_t>(ni)] = dist[static_cast<size_t>(cur)] + 1;
      if (parent) (*parent)[static_cast<size_t>(ni)] = cur;
      q.push_back(ni);
    }
  }
  return dist;
}

int action_towards(double x, double y, double tx, double ty, double dead) {
  const int dx = tx - x > dead ? 1 : (tx - x < -dead ? -1 : 0);
  const int dy = ty - y > dead ? 1 : (ty - y < -dead ? -1 : 0);
  for (int a = 0; a < kNumDiscreteActions; ++a)
    if (kDirections[static_cast<size_t>(a)].dx == dx &&
        kDirections[static_cast<size_t>(a)].dy == dy)
      return a;
  return 0;
}

}  // namespace laof::envs
