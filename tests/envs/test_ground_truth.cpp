// Ground truth against the rendered frames: flow warps o_t onto o_t+1, masks are the agent's
// pixels, and the documented colour prompts find the agent.
#include <gtest/gtest.h>

#include <cmath>
#include <ostream>
#include <string>
#include <vector>

#include "env_test_util.h"
#include "envs/env.h"
#include "envs/palette.h"
#include "envs/policy.h"
#include "envs/render.h"

namespace laof::envs {
namespace {

struct FlowCase {
  std::string task;
  int render_scale;
  double bg_motion, shake;
  // Tolerances on the agent's interior pixels (stated in the test name's table below).
  double max_mean_err;  // mean over pixels of the max-abs channel difference, 0..255
  double min_exact;     // fraction of pixels within 8 levels
  double zero_ratio;    // zero flow's error on moving steps is at least this many times larger
  double min_land;      // fraction of agent pixels the flow carries onto the next mask
};

void PrintTo(const FlowCase& c, std::ostream* os) {
  *os << c.task << " render_scale " << c.render_scale << " bg_motion " << c.bg_motion << " shake "
      << c.shake;
}

std::string case_name(const ::testing::TestParamInfo<FlowCase>& i) {
  return i.param.task + "_x" + std::to_string(i.param.render_scale) +
         (i.param.shake > 0 ? "_shake" : "");
}

class FlowWarp : public ::testing::TestWithParam<FlowCase> {};

// Warping o_t by gt_flow reproduces o_t+1 on the agent's pixels (interior pixels whose target
// is still agent: boundaries mix colours with area averaging, and the fish's shape changes
// when it grows or turns). Zero flow must do clearly worse where the agent moved.
TEST_P(FlowWarp, WarpingByGroundTruthReproducesTheNextFrame) {
  const FlowCase& c = GetParam();
  Knobs k;
  k.render_scale = c.render_scale;
  k.bg_motion = c.bg_motion;
  k.camera_shake = c.shake;
  k.lighting = 0;  // lighting changes colours between frames (not motion)
  k.texture_change = 0;
  auto env = make_env(c.task, k);
  ExpertPolicy p(0.3, 11);
  test::WarpStats total, moved;
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    env->reset(seed);
    p.begin_episode(seed);
    for (int i = 0; i < 80 && !env->done(); ++i) {
      const std::vector<uint8_t> o0(env->obs().begin(), env->obs().end());
      const std::vector<uint8_t> m0(env->mask().begin(), env->mask().end());
      env->step(p.act(*env));
      const test::WarpStats w =
          test::warp_stats(o0, m0, env->flow(), env->obs(), env->mask(), env->obs_size());
      total.pixels += w.pixels;
      total.err_flow += w.err_flow;
      total.err_zero += w.err_zero;
      total.exact += w.exact;
      total.agent += w.agent;
      total.land_flow += w.land_flow;
      total.land_zero += w.land_zero;
      if (w.moved) {
        moved.pixels += w.pixels;
        moved.err_flow += w.err_flow;
        moved.err_zero += w.err_zero;
        moved.agent += w.agent;
        moved.land_flow += w.land_flow;
        moved.land_zero += w.land_zero;
      }
    }
  }
  ASSERT_GT(total.pixels, 300);
  ASSERT_GT(moved.pixels, 100) << "the agent should move";
  const double mean = total.err_flow / static_cast<double>(total.pixels);
  const double exact = static_cast<double>(total.exact) / static_cast<double>(total.pixels);
  EXPECT_LE(mean, c.max_mean_err) << c.task;
  EXPECT_GE(exact, c.min_exact) << c.task;
  const double mean_moved = moved.err_flow / static_cast<double>(moved.pixels);
  const double zero_moved = moved.err_zero / static_cast<double>(moved.pixels);
  EXPECT_LT(mean_moved * c.zero_ratio, zero_moved)
      << c.task << ": gt flow " << mean_moved << " vs zero flow " << zero_moved;
  // Geometry: the agent's pixels land on the agent.
  const double land = static_cast<double>(total.land_flow) / static_cast<double>(total.agent);
  const double land_zero_moved =
      static_cast<double>(moved.land_zero) / static_cast<double>(moved.agent);
  const double land_moved = static_cast<double>(moved.land_flow) / static_cast<double>(moved.agent);
  EXPECT_GE(land, c.min_land) << c.task;
  EXPECT_GT(land_moved, land_zero_moved) << c.task;
  RecordProperty("mean_err", std::to_string(mean));
  RecordProperty("exact_fraction", std::to_string(exact));
}

// Tolerances. Render scale 1: sprites move by whole pixels, so interior pixels warp exactly
// (mean error <= 1 level, >= 98 % within 8 levels; fish <= 3 / 95 %: its scale changes when it
// grows or turns and the rasterised shape is not exactly the scaled one). reach: its links
// rotate, and a rotated 4-pixel-wide banded link is resampled by the rasteriser, so warping
// is approximate (<= 12 levels mean, >= 60 % within 8, zero flow >= 1.3x worse).
// Render scale 2: frames are 2x2 averages and motion can be half a pixel, so bilinear warping
// blurs edges (<= 25 levels mean, >= 50 % within 8). Of the agent's pixels (boundaries
// included) >= 93 % land on the agent in the next frame at scale 1 (>= 80 % at scale 2, where
// the mask is a 2x2 majority vote and boundary flows are block means), more than with zero
// flow.
INSTANTIATE_TEST_SUITE_P(Tasks, FlowWarp,
                         ::testing::Values(FlowCase{"fish", 1, 0, 0, 3, 0.95, 2, 0.93},
                                           FlowCase{"chase", 1, 0, 0, 1, 0.98, 2, 0.93},
                                           FlowCase{"leap", 1, 0, 0, 1, 0.98, 2, 0.93},
                                           FlowCase{"heist", 1, 0, 0, 1, 0.98, 2, 0.93},
                                           FlowCase{"reach", 1, 0, 0, 12, 0.6, 1.3, 0.93},
                                           FlowCase{"fish", 1, 0.7, 1.5, 3, 0.95, 2, 0.93},
                                           FlowCase{"heist", 1, 0.7, 1.5, 1, 0.98, 2, 0.93},
                                           FlowCase{"reach", 1, 0.7, 1.5, 12, 0.6, 1.3, 0.93},
                                           FlowCase{"fish", 2, 0, 0, 25, 0.5, 2, 0.8},
                                           FlowCase{"chase", 2, 0, 1.0, 25, 0.5, 2, 0.8},
                                           FlowCase{"leap", 2, 0, 0, 25, 0.5, 2, 0.8},
                                           FlowCase{"reach", 2, 0, 0, 25, 0.5, 1.3, 0.8}),
                         case_name);

// ---------------------------------------------------------------- renderer, exactly

class RendererExact : public ::testing::Test {
 protected:
  void SetUp() override {
    r.configure(64, 1, true);
    cv::Mat tile(64, 64, CV_8UC3);
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x)
        tile.at<cv::Vec3b>(y, x) =
            cv::Vec3b(uint8_t(x * 4), uint8_t(y * 4), uint8_t((x * 7 + y * 13) % 256));
    r.set_background_tiles({tile});
    Scene st;
    st.begin(2, 0, 0);
    st.rect(0, 0, 64, 4, {200, 0, 0});
    r.set_static(st);
  }
  Renderer r;
};

TEST_F(RendererExact, FlowOfBackgroundStaticSpriteRigidAndGhost) {
  Scene s0, s1;
  s0.bg_x = 3;
  s1.bg_x = 5;  // background scrolls 2 px right
  s0.begin(10, 20, 30, true);
  s0.rect(-3, -3, 3, 3, {0, 255, 0});
  s0.begin_rigid(11, 40, 40, 0.0);
  s0.rect(0, -1, 12, 1, {255, 255, 0});
  s0.begin(12, 10, 50);  // removed at t+1 with a ghost
  s0.circle(0, 0, 3, {0, 0, 255});
  s0.begin(13, 55, 50);  // removed without a ghost: static
  s0.circle(0, 0, 3, {0, 255, 255});
  s1.bg_x = 5;
  s1.begin(10, 22, 29, true);
  s1.rect(-3, -3, 3, 3, {0, 255, 0});
  s1.begin_rigid(11, 40, 40, 0.3);
  s1.rect(0, -1, 12, 1, {255, 255, 0});
  s1.ghost(12, 13, 50);
  r.render(s0, 1, -1, true);
  const cv::Mat ids0 = r.id_map().clone();
  const std::vector<uint8_t> o0(r.obs().begin(), r.obs().end());
  const std::vector<uint8_t> m0(r.mask().begin(), r.mask().end());
  r.render(s1, 2, 1, false);  // camera shake changes by (+1, +2)
  const auto f = r.flow();
  auto at = [&](int x, int y) {
    return std::pair<float, float>{f[(y * 64 + x) * 2], f[(y * 64 + x) * 2 + 1]};
  };
  // Sprite: (20,30) + shake (1,-1) = (21,29) at t; (22,29) + shake (2,1) = (24,30) at t+1.
  EXPECT_EQ(at(21, 29), (std::pair<float, float>{3.f, 1.f}));
  EXPECT_EQ(m0[29 * 64 + 21], 1);
  // Background: scroll +2 plus shake (+1, +2).
  EXPECT_EQ(ids0.at<uint8_t>(60, 40), 0);
  EXPECT_EQ(at(40, 60), (std::pair<float, float>{3.f, 2.f}));
  // Static layer: shake only.
  EXPECT_EQ(ids0.at<uint8_t>(1, 30), 1);
  EXPECT_EQ(at(30, 1), (std::pair<float, float>{1.f, 2.f}));
  // Ghost: +3 world units plus shake.
  EXPECT_EQ(at(11, 49), (std::pair<float, float>{4.f, 2.f}));
  // Gone without a ghost: static, moves with the camera.
  EXPECT_EQ(at(56, 49), (std::pair<float, float>{1.f, 2.f}));
  // Rigid rotation by 0.3 about its origin (41, 39) at t, to (42, 41) at t+1.
  const double c = std::cos(0.3), s = std::sin(0.3);
  for (int x = 44; x < 50; ++x) {
    const int y = 39;
    ASSERT_EQ(ids0.at<uint8_t>(y, x), 3) << x;
    const double ex = 42 + c * (x - 41) - s * (y - 39) - x,
                 ey = 41 + s * (x - 41) + c * (y - 39) - y;
    EXPECT_NEAR(at(x, y).first, ex, 1e-4);
    EXPECT_NEAR(at(x, y).second, ey, 1e-4);
  }
  // Warping background pixels by the flow is exact where they stay background.
  const cv::Mat& ids1 = r.id_map();
  int checked = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      if (ids0.at<uint8_t>(y, x) != 0) continue;
      const auto [u, v] = at(x, y);
      const int tx = x + static_cast<int>(u), ty = y + static_cast<int>(v);
      if (tx < 0 || ty < 0 || tx >= 64 || ty >= 64 || ids1.at<uint8_t>(ty, tx) != 0) continue;
      for (int ch = 0; ch < 3; ++ch)
        ASSERT_EQ(o0[(y * 64 + x) * 3 + ch], r.obs()[(ty * 64 + tx) * 3 + ch]) << x << "," << y;
      ++checked;
    }
  EXPECT_GT(checked, 2500);
}

TEST_F(RendererExact, RenderScaleAveragesFlowAndVotesTheMask) {
  Renderer big;
  big.configure(32, 4, true);
  Scene s0, s1;
  s0.begin(5, 20, 20, true);
  s0.rect(-4, -4, 4, 4, {0, 255, 0});
  s1.begin(5, 21, 20, true);  // 1 world unit = 0.5 stored px (32 px from a 64-unit world)
  s1.rect(-4, -4, 4, 4, {0, 255, 0});
  big.render(s0, 0, 0, true);
  const std::vector<uint8_t> m0(big.mask().begin(), big.mask().end());
  big.render(s1, 0, 0, false);
  // Interior stored pixel (10, 10): render pixels 40..43 all agent, motion 2 render px = 0.5.
  EXPECT_FLOAT_EQ(big.flow()[(10 * 32 + 10) * 2], 0.5f);
  EXPECT_FLOAT_EQ(big.flow()[(10 * 32 + 10) * 2 + 1], 0.f);
  int n = 0;
  for (uint8_t v : m0) n += v;
  EXPECT_EQ(n, 16);  // 8 x 8 units = 4 x 4 stored pixels
}

// ---------------------------------------------------------------- masks

struct MaskCase {
  std::string task;
  std::vector<Rgb> agent_colors;  // every colour the agent is drawn with
};

void PrintTo(const MaskCase& c, std::ostream* os) {
  *os << c.task;
}

class MaskMatchesPixels : public ::testing::TestWithParam<MaskCase> {};

// The mask is exactly where the agent was drawn: every pixel in the agent's body colour is in
// the mask, and (nearly) every mask pixel has one of the agent's colours (render scale 1, no
// jitter / lighting).
TEST_P(MaskMatchesPixels, MaskIsTheAgentsPixels) {
  const MaskCase& c = GetParam();
  Knobs k;
  k.lighting = 0;
  k.texture_change = 0;
  auto env = make_env(c.task, k);
  ExpertPolicy p(0.2, 3);
  int64_t body_out = 0, body_in = 0, mask_px = 0, mask_colored = 0;
  for (uint64_t seed = 4; seed < 7; ++seed) {
    env->reset(seed);
    p.begin_episode(seed);
    for (int i = 0; i < 60 && !env->done(); ++i) {
      const auto o = env->obs();
      const auto m = env->mask();
      for (size_t q = 0; q < m.size(); ++q) {
        const Rgb px{o[3 * q], o[3 * q + 1], o[3 * q + 2]};
        auto same = [&](Rgb a) { return a.r == px.r && a.g == px.g && a.b == px.b; };
        if (same(c.agent_colors[0])) (m[q] ? body_in : body_out)++;
        if (m[q]) {
          ++mask_px;
          for (const Rgb& a : c.agent_colors) mask_colored += same(a);
        }
      }
      env->step(p.act(*env));
    }
  }
  EXPECT_GT(body_in, 100);
  EXPECT_EQ(body_out, 0) << "agent-coloured pixels outside the mask";
  EXPECT_EQ(mask_colored, mask_px) << "mask pixels not in an agent colour";
}

INSTANTIATE_TEST_SUITE_P(
    Tasks, MaskMatchesPixels,
    ::testing::Values(
        MaskCase{"fish", {palette::kFishAgent, palette::kBlack}},
        MaskCase{"chase", {palette::kChaseAgent, palette::kWhite}},
        MaskCase{"leap", {palette::kLeapAgent, palette::kWhite}},
        MaskCase{"heist", {palette::kHeistAgent, {20, 60, 30}}},
        MaskCase{"reach", {palette::kReachAgent, {200, 160, 20}, {110, 90, 15}, {215, 170, 25}}}),
    [](const auto& p) { return p.param.task; });

// The documented colour prompt (tasks.h) finds the agent: an HSV threshold for the prompt's
// colours has IoU >= 0.6 with the mask over an episode, also with colour jitter 1.
struct PromptCase {
  std::string task;
  double jitter;
};

void PrintTo(const PromptCase& c, std::ostream* os) {
  *os << c.task << " jitter " << c.jitter;
}

class PromptFindsAgent : public ::testing::TestWithParam<PromptCase> {};

bool prompt_hit(const std::string& prompt, Rgb c) {
  const palette::Hsv h = palette::to_hsv(c);
  const bool vivid = h.s >= 0.5f && h.v >= 0.5f;
  if (prompt == "green") return vivid && h.h >= 100 && h.h <= 160;
  if (prompt == "purple") return vivid && h.h >= 260 && h.h <= 300;
  if (prompt == "yellow") return vivid && h.h >= 40 && h.h <= 62;
  if (prompt == "orange-white")
    return (vivid && h.h >= 15 && h.h <= 40) || (h.s < 0.15f && h.v > 0.85f);
  return false;
}

TEST_P(PromptFindsAgent, IoUWithMask) {
  const PromptCase& c = GetParam();
  Knobs k;
  k.color_jitter = c.jitter;
  k.lighting = 0;
  auto env = make_env(c.task, k);
  const std::string prompt = env->info().agent_prompt;
  ExpertPolicy p(0.2, 3);
  int64_t inter = 0, uni = 0;
  for (uint64_t seed = 1; seed <= 2; ++seed) {
    env->reset(seed);
    p.begin_episode(seed);
    for (int i = 0; i < 50 && !env->done(); ++i) {
      const auto o = env->obs();
      const auto m = env->mask();
      for (size_t q = 0; q < m.size(); ++q) {
        const bool hit = prompt_hit(prompt, {o[3 * q], o[3 * q + 1], o[3 * q + 2]});
        inter += hit && m[q];
        uni += hit || m[q];
      }
      env->step(p.act(*env));
    }
  }
  ASSERT_GT(uni, 0);
  EXPECT_GE(static_cast<double>(inter) / static_cast<double>(uni), 0.6)
      << c.task << " prompt " << prompt;
}

INSTANTIATE_TEST_SUITE_P(Tasks, PromptFindsAgent,
                         ::testing::Values(PromptCase{"fish", 0}, PromptCase{"chase", 0},
                                           PromptCase{"leap", 0}, PromptCase{"heist", 0},
                                           PromptCase{"reach", 0}, PromptCase{"fish", 1},
                                           PromptCase{"chase", 1}, PromptCase{"leap", 1},
                                           PromptCase{"heist", 1}, PromptCase{"reach", 1}),
                         [](const auto& p) {
                           return p.param.task + (p.param.jitter > 0 ? "_jitter" : "");
                         });

}  // namespace
}  // namespace laof::envs
