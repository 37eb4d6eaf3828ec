#include "envs/render.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace laof::envs {

// ---------------------------------------------------------------- Scene

void Scene::clear() {
  objects.clear();
  shapes.clear();
  ghosts.clear();
  bg_x = bg_y = 0;
  bg_tile = 0;
  bg_gain = 1;
  light = {1, 1, 1};
}

void Scene::begin(uint32_t key, double x, double y, bool agent) {
  SceneObject o;
  o.key = key;
  o.agent = agent;
  o.pixel_rigid = true;
  o.x = x;
  o.y = y;
  o.first_shape = static_cast<uint32_t>(shapes.size());
  objects.push_back(o);
}

void Scene::begin_scaled(uint32_t key, double x, double y, double sx, double sy, bool agent) {
  begin(key, x, y, agent);
  objects.back().sx = sx;
  objects.back().sy = sy;
}

void Scene::begin_rigid(uint32_t key, double x, double y, double angle, bool agent) {
  begin(key, x, y, agent);
  objects.back().pixel_rigid = false;
  objects.back().angle = angle;
}

void Scene::add(const Shape& s) {
  if (objects.empty()) throw std::logic_error("Scene: shape added before begin()");
  shapes.push_back(s);
  objects.back().num_shapes++;
}

void Scene::rect(float x0, float y0, float x1, float y1, Rgb c) {
  Shape s;
  s.kind = ShapeKind::kRect;
  s.color = c;
  s.v[0] = x0, s.v[1] = y0, s.v[2] = x1, s.v[3] = y1;
  add(s);
}

void Scene::circle(float cx, float cy, float r, Rgb c) {
  Shape s;
  s.kind = ShapeKind::kCircle;
  s.color = c;
  s.v[0] = cx, s.v[1] = cy, s.v[2] = r;
  add(s);
}

void Scene::ellipse(float cx, float cy, float ax, float ay, Rgb c) {
  Shape s;
  s.kind = ShapeKind::kEllipse;
  s.color = c;
  s.v[0] = cx, s.v[1] = cy, s.v[2] = ax, s.v[3] = ay;
  add(s);
}

void Scene::poly(std::initializer_list<float> xy, Rgb c) {
  if (xy.size() < 6 || xy.size() > 16 || xy.size() % 2 != 0)
    throw std::logic_error("Scene::poly: needs 3..8 vertices");
  Shape s;
  s.kind = ShapeKind::kPoly;
  s.color = c;
  s.n = static_cast<uint8_t>(xy.size() / 2);
  std::copy(xy.begin(), xy.end(), s.v.begin());
  add(s);
}

void Scene::ghost(uint32_t key, double x, double y, double angle) {
  ghosts.push_back({key, x, y, angle});
}

// ---------------------------------------------------------------- Renderer

namespace {

cv::Scalar scalar(Rgb c) {
  return cv::Scalar(c.r, c.g, c.b);
}

int iround(double v) {
  return static_cast<int>(std::lround(v));
}

int pmod(int a, int n) {
  const int m = a % n;
  return m < 0 ? m + n : m;
}

}  // namespace

void Renderer::configure(int obs_size, int render_scale, bool ground_truth) {
  if (obs_size < 1 || render_scale < 1) throw std::invalid_argument("Renderer: bad sizes");
  S_ = obs_size;
  k_ = render_scale;
  R_ = S_ * k_;
  f_ = R_ / 64.0;
  gt_ = ground_truth;
  for (Frame* fr : {&cur_, &prev_}) {
    fr->img.create(R_, R_, CV_8UC3);
    fr->ids.create(R_, R_, CV_8UC1);
    fr->img.setTo(cv::Scalar::all(0));
    fr->ids.setTo(cv::Scalar::all(0));
    fr->poses.clear();
    fr->by_key.clear();
  }
  obs_.assign(static_cast<size_t>(S_) * S_ * 3, 0);
  mask_.assign(gt_ ? static_cast<size_t>(S_) * S_ : 0, 0);
  flow_.assign(gt_ ? static_cast<size_t>(S_) * S_ * 2 : 0, 0.f);
  render_flow_.assign(gt_ && k_ > 1 ? static_cast<size_t>(R_) * R_ * 2 : 0, 0.f);
  lut_.create(1, 256, CV_8UC3);
  has_static_ = false;
}

void Renderer::set_background_tiles(std::vector<cv::Mat> tiles) {
  for (const cv::Mat& t : tiles)
    if (t.rows != R_ || t.cols != R_ || t.type() != CV_8UC3)
      throw std::invalid_argument("Renderer: background tiles must be R x R CV_8UC3");
  tiles_ = std::move(tiles);
}

void Renderer::clear_static() {
  has_static_ = false;
}

void Renderer::set_static(const Scene& s) {
  static_img_.create(R_, R_, CV_8UC3);
  static_cover_.create(R_, R_, CV_8UC1);
  static_img_.setTo(cv::Scalar::all(0));
  static_cover_.setTo(cv::Scalar::all(0));
  for (const SceneObject& o : s.objects) {
    const Pose p = pose_of(o, 0, 0);
    draw_object(s, o, p, static_img_, &static_cover_, 1);
  }
  has_static_ = true;
}

Renderer::Pose Renderer::pose_of(const SceneObject& o, int sx, int sy) const {
  Pose p;
  p.key = o.key;
  p.agent = o.agent;
  p.pixel_rigid = o.pixel_rigid;
  p.sx = o.sx;
  p.sy = o.sy;
  if (o.pixel_rigid) {
    p.tx = iround(f_ * o.x) + sx;
    p.ty = iround(f_ * o.y) + sy;
  } else {
    p.tx = f_ * o.x + sx;
    p.ty = f_ * o.y + sy;
    p.angle = o.angle;
  }
  return p;
}

void Renderer::draw_object(const Scene& s, const SceneObject& o, const Pose& p, cv::Mat& img,
                           cv::Mat* ids, int id) const {
  const cv::Scalar idc(id);
  const double fx = f_ * p.sx, fy = f_ * p.sy;  // render pixels per shape unit
  for (uint32_t i = o.first_shape; i < o.first_shape + o.num_shapes; ++i) {
    const Shape& sh = s.shapes[i];
    const cv::Scalar col = scalar(sh.color);
    if (p.pixel_rigid) {
      const int tx = static_cast<int>(p.tx), ty = static_cast<int>(p.ty);
      switch (sh.kind) {
        case ShapeKind::kRect: {
          int x0 = iround(fx * sh.v[0]), y0 = iround(fy * sh.v[1]);
          int x1 = iround(fx * sh.v[2]), y1 = iround(fy * sh.v[3]);
          if (x1 < x0) std::swap(x0, x1);
          if (y1 < y0) std::swap(y0, y1);
          x1 = std::max(x0 + 1, x1);
          y1 = std::max(y0 + 1, y1);
          const cv::Point a(tx + x0, ty + y0), b(tx + x1 - 1, ty + y1 - 1);
          cv::rectangle(img, a, b, col, cv::FILLED, cv::LINE_8);
          if (ids) cv::rectangle(*ids, a, b, idc, cv::FILLED, cv::LINE_8);
          break;
        }
        case ShapeKind::kCircle:
          if (std::fabs(p.sx) == std::fabs(p.sy)) {
            const cv::Point c(tx + iround(fx * sh.v[0]), ty + iround(fy * sh.v[1]));
            const int r = iround(std::fabs(fx) * sh.v[2]);
            cv::circle(img, c, r, col, cv::FILLED, cv::LINE_8);
            if (ids) cv::circle(*ids, c, r, idc, cv::FILLED, cv::LINE_8);
            break;
          }
          [[fallthrough]];
        case ShapeKind::kEllipse: {
          const bool circ = sh.kind == ShapeKind::kCircle;
          const cv::Point c(tx + iround(fx * sh.v[0]), ty + iround(fy * sh.v[1]));
          const cv::Size ax(std::max(1, iround(std::fabs(fx) * sh.v[2])),
                            std::max(1, iround(std::fabs(fy) * sh.v[circ ? 2 : 3])));
          cv::ellipse(img, c, ax, 0, 0, 360, col, cv::FILLED, cv::LINE_8);
          if (ids) cv::ellipse(*ids, c, ax, 0, 0, 360, idc, cv::FILLED, cv::LINE_8);
          break;
        }
        case ShapeKind::kPoly: {
          cv::Point pts[8];
          for (int k = 0; k < sh.n; ++k)
            pts[k] = cv::Point(tx + iround(fx * sh.v[2 * k]), ty + iround(fy * sh.v[2 * k + 1]));
          cv::fillConvexPoly(img, pts, sh.n, col, cv::LINE_8);
          if (ids) cv::fillConvexPoly(*ids, pts, sh.n, idc, cv::LINE_8);
          break;
        }
      }
    } else {
      // Rigid: p = t + f * Rot(angle) * local, drawn with 4 fractional bits.
      constexpr int kShift = 4;
      constexpr double kOne = 1 << kShift;
      const double c = std::cos(p.angle), sn = std::sin(p.angle);
      auto tr = [&](double lx, double ly) {
        lx *= p.sx;
        ly *= p.sy;
        const double x = p.tx + f_ * (c * lx - sn * ly), y = p.ty + f_ * (sn * lx + c * ly);
        return cv::Point(iround(x * kOne), iround(y * kOne));
      };
      switch (sh.kind) {
        case ShapeKind::kRect: {
          const cv::Point pts[4] = {tr(sh.v[0], sh.v[1]), tr(sh.v[2], sh.v[1]),
                                    tr(sh.v[2], sh.v[3]), tr(sh.v[0], sh.v[3])};
          cv::fillConvexPoly(img, pts, 4, col, cv::LINE_8, kShift);
          if (ids) cv::fillConvexPoly(*ids, pts, 4, idc, cv::LINE_8, kShift);
          break;
        }
        case ShapeKind::kCircle: {
          const cv::Point cc = tr(sh.v[0], sh.v[1]);
          const int r = iround(f_ * std::fabs(p.sx) * sh.v[2] * kOne);
          cv::circle(img, cc, r, col, cv::FILLED, cv::LINE_8, kShift);
          if (ids) cv::circle(*ids, cc, r, idc, cv::FILLED, cv::LINE_8, kShift);
          break;
        }
        case ShapeKind::kEllipse: {
          const cv::Point cc = tr(sh.v[0], sh.v[1]);
          const cv::Size ax(iround(f_ * std::fabs(p.sx) * sh.v[2] * kOne),
                            iround(f_ * std::fabs(p.sy) * sh.v[3] * kOne));
          const double deg = p.angle * 180.0 / M_PI;
          cv::ellipse(img, cc, ax, deg, 0, 360, col, cv::FILLED, cv::LINE_8, kShift);
          if (ids) cv::ellipse(*ids, cc, ax, deg, 0, 360, idc, cv::FILLED, cv::LINE_8, kShift);
          break;
        }
        case ShapeKind::kPoly: {
          cv::Point pts[8];
          for (int k = 0; k < sh.n; ++k) pts[k] = tr(sh.v[2 * k], sh.v[2 * k + 1]);
          cv::fillConvexPoly(img, pts, sh.n, col, cv::LINE_8, kShift);
          if (ids) cv::fillConvexPoly(*ids, pts, sh.n, idc, cv::LINE_8, kShift);
          break;
        }
      }
    }
  }
}

void Renderer::draw_background(const Scene& s, int sx, int sy) {
  cv::Mat& img = cur_.img;
  if (tiles_.empty()) {
    img.setTo(cv::Scalar::all(0));
  } else {
    const cv::Mat& tile =
        tiles_[static_cast<size_t>(pmod(s.bg_tile, static_cast<int>(tiles_.size())))];
    // out(x, y) = tile((x - ox) mod R, (y - oy) mod R)
    const int ox = pmod(iround(f_ * s.bg_x) + sx, R_), oy = pmod(iround(f_ * s.bg_y) + sy, R_);
    const int xs[2][3] = {{ox, 0, R_ - ox}, {0, R_ - ox, ox}};  // {dst x, src x, width}
    const int ys[2][3] = {{oy, 0, R_ - oy}, {0, R_ - oy, oy}};
    for (const auto& yb : ys)
      for (const auto& xb : xs) {
        if (xb[2] <= 0 || yb[2] <= 0) continue;
        tile(cv::Rect(xb[1], yb[1], xb[2], yb[2]))
            .copyTo(img(cv::Rect(xb[0], yb[0], xb[2], yb[2])));
      }
    if (s.bg_gain != 1.f) img.convertTo(img, -1, s.bg_gain, 0);
  }
  if (gt_) cur_.ids.setTo(cv::Scalar::all(0));
}

void Renderer::render(const Scene& scene, int sx, int sy, bool first) {
  if (scene.objects.size() > 254)
    throw std::logic_error("Renderer: at most 254 dynamic objects per frame, got " +
                           std::to_string(scene.objects.size()));
  if (!first) std::swap(prev_, cur_);
  cur_.sx = sx;
  cur_.sy = sy;
  draw_background(scene, sx, sy);
  cur_.poses.assign(2 + scene.objects.size(), Pose{});
  cur_.poses[0].tx = iround(f_ * scene.bg_x) + sx;
  cur_.poses[0].ty = iround(f_ * scene.bg_y) + sy;
  cur_.poses[1].tx = sx;
  cur_.poses[1].ty = sy;
  if (has_static_) {
    const int x0 = std::max(0, sx), x1 = std::min(R_, R_ + sx);
    const int y0 = std::max(0, sy), y1 = std::min(R_, R_ + sy);
    if (x1 > x0 && y1 > y0) {
      const cv::Rect dst(x0, y0, x1 - x0, y1 - y0), src(x0 - sx, y0 - sy, x1 - x0, y1 - y0);
      static_img_(src).copyTo(cur_.img(dst), static_cover_(src));
      if (gt_) cur_.ids(dst).setTo(cv::Scalar(1), static_cover_(src));
    }
  }
  for (size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    const Pose p = pose_of(o, sx, sy);
    cur_.poses[2 + i] = p;
    draw_object(scene, o, p, cur_.img, gt_ ? &cur_.ids : nullptr, static_cast<int>(2 + i));
  }
  if (scene.light[0] != 1.f || scene.light[1] != 1.f || scene.light[2] != 1.f) {
    auto* l = lut_.ptr<uint8_t>();
    for (int v = 0; v < 256; ++v)
      for (int c = 0; c < 3; ++c)
        l[3 * v + c] =
            cv::saturate_cast<uint8_t>(std::lround(v * scene.light[static_cast<size_t>(c)]));
    cv::LUT(cur_.img, lut_, cur_.img);
  }
  if (gt_) {
    cur_.by_key.clear();
    for (size_t id = 2; id < cur_.poses.size(); ++id)
      cur_.by_key.emplace_back(cur_.poses[id].key, static_cast<uint16_t>(id));
    std::sort(cur_.by_key.begin(), cur_.by_key.end());
    if (first) {
      std::fill(flow_.begin(), flow_.end(), 0.f);
      std::fill(render_flow_.begin(), render_flow_.end(), 0.f);
    } else {
      compute_flow(scene);
    }
  }
  reduce();
}

void Renderer::compute_flow(const Scene& next) {
  // Motion of every id of the previous frame: p' = A p + b.
  struct Motion {
    bool translate = true;
    double a00 = 1, a01 = 0, a10 = 0, a11 = 1, b0 = 0, b1 = 0;
  };
  std::array<Motion, 256> mo{};
  const int dsx = cur_.sx - prev_.sx, dsy = cur_.sy - prev_.sy;
  auto motion = [](const Pose& p0, const Pose& p1) {
    Motion m;
    if (p0.angle == p1.angle && p0.sx == p1.sx && p0.sy == p1.sy) {
      m.b0 = p1.tx - p0.tx;
      m.b1 = p1.ty - p0.ty;
      return m;
    }
    // Pose P(l) = t + Rot(a) diag(sx, sy) l (times f); M = P1 P0^-1: p' = A (p - t0) + t1
    // with A = Rot(a1) D1 D0^-1 Rot(-a0).
    const double c0 = std::cos(p0.angle), s0 = std::sin(p0.angle);
    const double c1 = std::cos(p1.angle), s1 = std::sin(p1.angle);
    const double kx = p0.sx != 0 ? p1.sx / p0.sx : 1, ky = p0.sy != 0 ? p1.sy / p0.sy : 1;
    // Rot(-a0) = [[c0, s0], [-s0, c0]]; D = diag(kx, ky); Rot(a1) = [[c1, -s1], [s1, c1]].
    const double r00 = kx * c0, r01 = kx * s0, r10 = -ky * s0, r11 = ky * c0;  // D Rot(-a0)
    m.translate = false;
    m.a00 = c1 * r00 - s1 * r10;
    m.a01 = c1 * r01 - s1 * r11;
    m.a10 = s1 * r00 + c1 * r10;
    m.a11 = s1 * r01 + c1 * r11;
    m.b0 = p1.tx - (m.a00 * p0.tx + m.a01 * p0.ty);
    m.b1 = p1.ty - (m.a10 * p0.tx + m.a11 * p0.ty);
    return m;
  };
  mo[0] = motion(prev_.poses[0], cur_.poses[0]);
  mo[1].b0 = dsx;
  mo[1].b1 = dsy;
  for (size_t id = 2; id < prev_.poses.size(); ++id) {
    const Pose& p0 = prev_.poses[id];
    const auto it = std::lower_bound(cur_.by_key.begin(), cur_.by_key.end(),
                                     std::make_pair(p0.key, uint16_t{0}));
    if (it != cur_.by_key.end() && it->first == p0.key) {
      mo[id] = motion(p0, cur_.poses[it->second]);
      continue;
    }
    const Ghost* g = nullptr;
    for (const Ghost& gh : next.ghosts)
      if (gh.key == p0.key) g = &gh;
    if (g != nullptr) {
      SceneObject o;
      o.key = g->key;
      o.pixel_rigid = p0.pixel_rigid;
      o.x = g->x;
      o.y = g->y;
      o.angle = g->angle;
      o.sx = p0.sx;
      o.sy = p0.sy;
      mo[id] = motion(p0, pose_of(o, cur_.sx, cur_.sy));
    } else {
      Pose p1 = p0;  // static in the world: moves with the camera only
      p1.tx += dsx;
      p1.ty += dsy;
      mo[id] = motion(p0, p1);
    }
  }
  float* out = k_ == 1 ? flow_.data() : render_flow_.data();
  for (int y = 0; y < R_; ++y) {
    const uint8_t* idr = prev_.ids.ptr<uint8_t>(y);
    float* o = out + static_cast<size_t>(y) * R_ * 2;
    for (int x = 0; x < R_; ++x) {
      const Motion& m = mo[idr[x]];
      if (m.translate) {
        o[2 * x] = static_cast<float>(m.b0);
        o[2 * x + 1] = static_cast<float>(m.b1);
      } else {
        o[2 * x] = static_cast<float>(m.a00 * x + m.a01 * y + m.b0 - x);
        o[2 * x + 1] = static_cast<float>(m.a10 * x + m.a11 * y + m.b1 - y);
      }
    }
  }
  if (k_ > 1) {
    const float inv = 1.f / static_cast<float>(k_ * k_ * k_);
    for (int Y = 0; Y < S_; ++Y)
      for (int X = 0; X < S_; ++X) {
        float su = 0, sv = 0;
        for (int dy = 0; dy < k_; ++dy) {
          const float* r =
              out + (static_cast<size_t>(Y * k_ + dy) * R_ + static_cast<size_t>(X * k_)) * 2;
          for (int dx = 0; dx < k_; ++dx) {
            su += r[2 * dx];
            sv += r[2 * dx + 1];
          }
        }
        flow_[(static_cast<size_t>(Y) * S_ + X) * 2] = su * inv;
        flow_[(static_cast<size_t>(Y) * S_ + X) * 2 + 1] = sv * inv;
      }
  }
}

void Renderer::reduce() {
  if (k_ == 1) {
    std::copy(cur_.img.datastart, cur_.img.dataend, obs_.begin());
  } else {
    cv::Mat dst(S_, S_, CV_8UC3, obs_.data());
    cv::resize(cur_.img, dst, cv::Size(S_, S_), 0, 0, cv::INTER_AREA);
  }
  if (!gt_) return;
  std::array<uint8_t, 256> agent{};
  for (size_t id = 2; id < cur_.poses.size(); ++id) agent[id] = cur_.poses[id].agent ? 1 : 0;
  if (k_ == 1) {
    for (int y = 0; y < S_; ++y) {
      const uint8_t* idr = cur_.ids.ptr<uint8_t>(y);
      uint8_t* m = mask_.data() + static_cast<size_t>(y) * S_;
      for (int x = 0; x < S_; ++x) m[x] = agent[idr[x]];
    }
    return;
  }
  const int half = k_ * k_;
  for (int Y = 0; Y < S_; ++Y)
    for (int X = 0; X < S_; ++X) {
      int n = 0;
      for (int dy = 0; dy < k_; ++dy) {
        const uint8_t* idr = cur_.ids.ptr<uint8_t>(Y * k_ + dy) + X * k_;
        for (int dx = 0; dx < k_; ++dx) n += agent[idr[dx]];
      }
      mask_[static_cast<size_t>(Y) * S_ + X] = 2 * n >= half ? 1 : 0;
    }
}

std::span<const uint8_t> Renderer::render_obs() const {
  return {cur_.img.datastart, static_cast<size_t>(cur_.img.dataend - cur_.img.datastart)};
}

}  // namespace laof::envs
