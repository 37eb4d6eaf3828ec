// reach (in the spirit of LIBERO): a planar arm reaches or pushes the object an instruction
// names, among several.
//
// Arm: `joints` (2 or 3) links from a base at (32, 58); lengths (16, 13, 10) or (22, 18)
// units. Action: joint velocities in [-1, 1], 0.06 rad per step at 1. Joint 0 stays within
// [-pi, 0] (above the base), the others within [-2.6, 2.6]. The gripper is a ring of radius
// 2.6 at the tip; it pushes objects out of its way (objects are discs of radius 3 for contact).
// Objects (`objects`, default 3): distinct colour + shape pairs ("red circle", "blue square",
// "green triangle", ...). Each episode is "push" with probability push_fraction, else
// "reach": instruction "reach the <object>" (success: the gripper touches it) or "push the
// <object> to the white ring" (success: the object's centre within 3.5 of the ring's).
// Reward 1 on success (terminal), else 0. Moving background objects (`distractors`), lighting
// changes and background texture changes are the distractors (defaults in tasks.h).
// Links are rigid objects: their flow is the exact rotation + translation of each link.
// Expert: damped least squares IK towards the target point (the object; for push, first a
// point behind the object as seen from the ring, then through the object towards the ring).
#include <array>
#include <cmath>

#include "envs/background.h"
#include "envs/floaters.h"
#include "envs/palette.h"
#include "envs/task_classes.h"

namespace laof::envs {
namespace reach_task {

constexpr double kBaseX = 32, kBaseY = 58, kRate = 0.06, kLinkW = 1.7, kGrip = 2.6, kObjR = 3;
constexpr double kPi = 3.141592653589793;
constexpr uint32_t kLinkKey = 1, kObjectKey = 50, kFloaterKey = 100;

struct Named {
  const char* name;
  Rgb color;
};
const Named kColors[5] = {{"red", palette::kRed},
                          {"blue", palette::kBlue},
                          {"green", palette::kGreen},
                          {"purple", palette::kPurple},
                          {"cyan", palette::kCyan}};
const char* const kShapes[3] = {"circle", "square", "triangle"};

class Reach final : public Env {
 public:
  Reach(const TaskInfo& info, const Knobs& k) : Env(info, k) {
    const int J = knobs_.joints;
    len_ = J == 3 ? std::vector<double>{16, 13, 10} : std::vector<double>{22, 18};
  }

  std::string instruction() const override { return instruction_; }

  Action expert_action() const override {
    double ex = 0, ey = 0;
    tip(theta_, ex, ey);
    const Obj& o = objs_[static_cast<size_t>(target_)];
    double tx = o.x, ty = o.y;
    if (push_) {
      double ux = gx_ - o.x, uy = gy_ - o.y;
      const double n = std::max(1e-9, std::hypot(ux, uy));
      ux /= n, uy /= n;
      const double along = (ex - o.x) * ux + (ey - o.y) * uy;  // + towards the ring
      const double across = -(ex - o.x) * uy + (ey - o.y) * ux;
      const double contact = kObjR + kGrip;
      if (along < -0.5 * contact && std::fabs(across) < 1.2) {
        tx = o.x + ux * 3, ty = o.y + uy * 3;  // push through the object
      } else if (along > -contact && std::hypot(ex - o.x, ey - o.y) < contact + 3) {
        // In front of or beside it: go around, on the side the gripper already is.
        const double side = across >= 0 ? 1 : -1;
        tx = o.x - ux * (contact + 1) - side * uy * (contact + 3);
        ty = o.y - uy * (contact + 1) + side * ux * (contact + 3);
      } else {
        tx = o.x - ux * (contact + 1), ty = o.y - uy * (contact + 1);
      }
    }
    // Damped least squares: dtheta = J^T (J J^T + l^2 I)^-1 e.
    const int J = knobs_.joints;
    std::array<double, 3> jx{}, jy{};
    joints(theta_, jx, jy);
    const double e0 = tx - ex, e1 = ty - ey;
    std::array<double, 3> c0{}, c1{};  // Jacobian columns
    for (int i = 0; i < J; ++i) {
      c0[static_cast<size_t>(i)] = -(ey - jy[static_cast<size_t>(i)]);
      c1[static_cast<size_t>(i)] = ex - jx[static_cast<size_t>(i)];
    }
    double a = 0, b = 0, d = 0;  // J J^T = [[a, b], [b, d]]
    for (int i = 0; i < J; ++i) {
      a += c0[static_cast<size_t>(i)] * c0[static_cast<size_t>(i)];
      b += c0[static_cast<size_t>(i)] * c1[static_cast<size_t>(i)];
      d += c1[static_cast<size_t>(i)] * c1[static_cast<size_t>(i)];
    }
    const double lam2 = 4.0;
    a += lam2, d += lam2;
    const double det = a * d - b * b;
    const double y0 = (d * e0 - b * e1) / det, y1 = (-b * e0 + a * e1) / det;
    std::vector<float> act(static_cast<size_t>(J));
    double mx = 0;
    std::array<double, 3> dt{};
    for (int i = 0; i < J; ++i) {
      dt[static_cast<size_t>(i)] =
          (c0[static_cast<size_t>(i)] * y0 + c1[static_cast<size_t>(i)] * y1) / kRate;
      mx = std::max(mx, std::fabs(dt[static_cast<size_t>(i)]));
    }
    const double s = mx > 1 ? 1 / mx : 1;
    for (int i = 0; i < J; ++i)
      act[static_cast<size_t>(i)] = static_cast<float>(dt[static_cast<size_t>(i)] * s);
    return Action::continuous(std::move(act));
  }

 protected:
  struct Obj {
    double x, y;
    int color, shape;
  };

  void task_reset(nn::CounterRng& layout) override {
    const int J = knobs_.joints;
    theta_.assign(static_cast<size_t>(J), 0);
    theta_[0] = -kPi / 2 + (layout.uniform() - 0.5);
    for (int i = 1; i < J; ++i) theta_[static_cast<size_t>(i)] = 1.6 * (layout.uniform() - 0.5);
    double reach = 0;
    for (double l : len_) reach += l;
    double ex = 0, ey = 0;
    tip(theta_, ex, ey);
    // Objects: distinct (colour, shape) pairs at reachable, separated places.
    objs_.clear();
    std::array<int, 15> pairs{};
    for (int i = 0; i < 15; ++i) pairs[static_cast<size_t>(i)] = i;
    for (int i = 14; i > 0; --i)
      std::swap(pairs[static_cast<size_t>(i)],
                pairs[layout.uniform_index(static_cast<uint64_t>(i + 1))]);
    push_ = layout.uniform() < knobs_.push_fraction;
    for (int i = 0; i < knobs_.objects; ++i) {
      Obj o{};
      o.color = pairs[static_cast<size_t>(i)] % 5;
      o.shape = pairs[static_cast<size_t>(i)] / 5;
      for (int tries = 0; tries < 200; ++tries) {
        place(layout, reach, o.x, o.y);
        bool ok = std::hypot(o.x - ex, o.y - ey) > 9;
        for (const Obj& p : objs_) ok &= std::hypot(o.x - p.x, o.y - p.y) > 10;
        if (ok) break;
      }
      objs_.push_back(o);
    }
    target_ = static_cast<int>(layout.uniform_index(objs_.size()));
    const Obj& t = objs_[static_cast<size_t>(target_)];
    gx_ = gy_ = -100;
    if (push_) {
      for (int tries = 0; tries < 200; ++tries) {
        place(layout, reach * 0.85, gx_, gy_);
        const double d = std::hypot(gx_ - t.x, gy_ - t.y);
        if (d < 12 || d > 24) continue;
        // The point behind the object must be reachable too.
        const double bx = t.x - (gx_ - t.x) / d * 7, by = t.y - (gy_ - t.y) / d * 7;
        if (std::hypot(bx - kBaseX, by - kBaseY) < reach * 0.95 && by < kBaseY - 4) break;
      }
    }
    const std::string name = std::string(kColors[t.color].name) + " " + kShapes[t.shape];
    instruction_ = push_ ? "push the " + name + " to the white ring" : "reach the " + name;
    floaters_.reset(
        knobs_.distractors, knobs_.distractor_speed,
        {jitter({150, 140, 130}, 13), jitter({110, 120, 140}, 14), jitter({140, 110, 120}, 15)},
        distractor_rng());
    mark_static_dirty();
  }

  Outcome task_step(const Action& a) override {
    Outcome o;
    const int J = knobs_.joints;
    for (int i = 0; i < J; ++i) {
      double& th = theta_[static_cast<size_t>(i)];
      th += kRate * a.values[static_cast<size_t>(i)];
      th = i == 0 ? std::clamp(th, -kPi, 0.0) : std::clamp(th, -2.6, 2.6);
    }
    double ex = 0, ey = 0;
    tip(theta_, ex, ey);
    for (Obj& ob : objs_) {  // the gripper pushes objects out of its way
      const double dx = ob.x - ex, dy = ob.y - ey, d = std::hypot(dx, dy);
      if (d < kObjR + kGrip) {
        const double ux = d > 1e-9 ? dx / d : 0, uy = d > 1e-9 ? dy / d : -1;
        ob.x = std::clamp(ex + ux * (kObjR + kGrip), kObjR, 64 - kObjR);
        ob.y = std::clamp(ey + uy * (kObjR + kGrip), kObjR, 64 - kObjR);
      }
    }
    const Obj& t = objs_[static_cast<size_t>(target_)];
    const bool ok = push_ ? std::hypot(t.x - gx_, t.y - gy_) < 3.5
                          : std::hypot(t.x - ex, t.y - ey) < kObjR + kGrip + 0.3;
    if (ok) {
      o.reward = 1;
      o.terminal = true;
      o.success = true;
    }
    floaters_.step(distractor_rng());
    return o;
  }

  void build_static(Scene& s) const override {
    s.begin(2, 0, 0);
    const Rgb base = jitter(palette::kDarkGray, 0);
    s.rect(24, 56, 40, 64, base);
    s.rect(26, 55, 38, 57, palette::scale(base, 1.3f));
    if (push_) {
      s.circle(static_cast<float>(gx_), static_cast<float>(gy_), 4.2f, palette::kWhite);
      s.circle(static_cast<float>(gx_), static_cast<float>(gy_), 3.2f, jitter({70, 70, 75}, 1));
    }
  }

  void build_scene(Scene& s) const override {
    floaters_.draw(s, kFloaterKey);
    for (size_t i = 0; i < objs_.size(); ++i) {
      const Obj& o = objs_[i];
      s.begin(kObjectKey + static_cast<uint32_t>(i), o.x, o.y);
      const Rgb c = jitter(kColors[o.color].color, 2 + o.color);
      const auto r = static_cast<float>(kObjR);
      if (o.shape == 0)
        s.circle(0, 0, r, c);
      else if (o.shape == 1)
        s.rect(-0.85f * r, -0.85f * r, 0.85f * r, 0.85f * r, c);
      else
        s.poly({0, -1.1f * r, r, 0.8f * r, -r, 0.8f * r}, c);
    }
    std::array<double, 3> jx{}, jy{};
    joints(theta_, jx, jy);
    double phi = 0;
    const int J = knobs_.joints;
    for (int i = 0; i < J; ++i) {
      phi += theta_[static_cast<size_t>(i)];
      const auto L = static_cast<float>(len_[static_cast<size_t>(i)]);
      const auto w = static_cast<float>(kLinkW);
      s.begin_rigid(kLinkKey + static_cast<uint32_t>(i), jx[static_cast<size_t>(i)],
                    jy[static_cast<size_t>(i)], phi, true);
      s.rect(0, -w, L, w, palette::kReachAgent);
      for (float q = 3; q + 1 < L; q += 3) s.rect(q, -w, q + 1, w, {215, 170, 25});  // bands
      s.circle(0, 0, 2.3f, {200, 160, 20});
      if (i == J - 1) {
        s.circle(L, 0, static_cast<float>(kGrip), palette::kReachAgent);
        s.circle(L, 0, 1.2f, {110, 90, 15});
      }
    }
  }

  std::vector<cv::Mat> make_backgrounds(nn::CounterRng& rng) const override {
    const int R = render_size();
    return {tile_stripes(R, jitter({120, 105, 95}, 7), jitter({140, 125, 112}, 8), 7, rng),
            tile_checker(R, jitter({95, 100, 110}, 9), jitter({125, 128, 135}, 10), 8, rng),
            tile_noise(R, jitter({90, 105, 95}, 11), jitter({135, 140, 128}, 12), rng)};
  }

 private:
  void place(nn::CounterRng& rng, double reach, double& x, double& y) const {
    const double r = 14 + (0.92 * reach - 14) * rng.uniform();
    const double a = -kPi + 0.35 + (kPi - 0.7) * rng.uniform();
    x = std::clamp(kBaseX + r * std::cos(a), kObjR + 1, 63 - kObjR);
    y = std::clamp(kBaseY + r * std::sin(a), kObjR + 1, kBaseY - 6);
  }

  void joints(const std::vector<double>& th, std::array<double, 3>& jx,
              std::array<double, 3>& jy) const {
    double x = kBaseX, y = kBaseY, phi = 0;
    for (size_t i = 0; i < th.size(); ++i) {
      jx[i] = x, jy[i] = y;
      phi += th[i];
      x += len_[i] * std::cos(phi);
      y += len_[i] * std::sin(phi);
    }
  }

  void tip(const std::vector<double>& th, double& x, double& y) const {
    x = kBaseX, y = kBaseY;
    double phi = 0;
    for (size_t i = 0; i < th.size(); ++i) {
      phi += th[i];
      x += len_[i] * std::cos(phi);
      y += len_[i] * std::sin(phi);
    }
  }

  std::vector<double> len_, theta_;
  std::vector<Obj> objs_;
  int target_ = 0;
  bool push_ = false;
  double gx_ = 0, gy_ = 0;
  std::string instruction_;
  Floaters floaters_;
};

}  // namespace reach_task

std::unique_ptr<Env> make_reach(const TaskInfo& info, const Knobs& k) {
  return std::make_unique<reach_task::Reach>(info, k);
}

}  // namespace laof::envs
