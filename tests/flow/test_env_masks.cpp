// Colour-prompt masks on frames rendered by the environments (compute/envs) against their
// exact agent masks. Built only when laof_envs exists.
#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "envs/env.h"
#include "envs/policy.h"
#include "envs/tasks.h"
#include "flow/mask.h"

namespace laof::flow {
namespace {

struct MaskScore {
  double iou = 0, precision = 0, recall = 0;
  int frames = 0, empty = 0;
};

MaskScore score(const std::string& task, int render_scale, int steps) {
  envs::Knobs k;
  k.render_scale = render_scale;
  auto env = envs::make_env(task, k);
  envs::ExpertPolicy expert(0.1, 3);
  const MaskSpec spec = parse_mask_spec(env->info().agent_prompt);
  int64_t inter = 0, uni = 0, pred = 0, truth = 0;
  MaskScore s;
  for (uint64_t seed = 1; s.frames < steps; ++seed) {
    env->reset(seed);
    expert.begin_episode(seed);
    while (!env->done() && s.frames < steps) {
      const int n = env->obs_size();
      const cv::Mat obs(n, n, CV_8UC3, const_cast<uint8_t*>(env->obs().data()));
      const cv::Mat gt = cv::Mat(n, n, CV_8UC1, const_cast<uint8_t*>(env->mask().data())) != 0;
      const int R = env->render_size();
      const cv::Mat render(R, R, CV_8UC3, const_cast<uint8_t*>(env->render_obs().data()));
      const MaskResult m = compute_mask_render(spec, render, obs.size());
      const cv::Mat p = m.mask != 0;
      inter += cv::countNonZero(gt & p);
      uni += cv::countNonZero(gt | p);
      pred += cv::countNonZero(p);
      truth += cv::countNonZero(gt);
      if (m.components == 0) ++s.empty;
      ++s.frames;
      env->step(expert.act(*env));
    }
  }
  s.iou = static_cast<double>(inter) / static_cast<double>(std::max<int64_t>(uni, 1));
  s.precision = static_cast<double>(inter) / static_cast<double>(std::max<int64_t>(pred, 1));
  s.recall = static_cast<double>(inter) / static_cast<double>(std::max<int64_t>(truth, 1));
  return s;
}

// The task's prompt (tasks.h) on 60 frames of expert play with default knobs, segmented at the
// stored size (render scale 1) and on 256 px renders reduced like the ground truth (render
// scale 4). Measured when the bounds were set: precision 1.000 everywhere; recall 1.000 except
// fish (0.87 / 0.98: its black eye is agent but not green) and chase (0.69 / 0.89: its white
// dot is agent but not purple).
TEST(EnvMasks, ColourPromptFindsTheAgent) {
  for (const auto& info : envs::all_tasks()) {
    for (int scale : {1, 4}) {
      const MaskScore s = score(info.name, scale, 60);
      std::printf("%-6s scale %d prompt %-14s IoU %.3f precision %.3f recall %.3f empty %d/%d\n",
                  info.name.c_str(), scale, info.agent_prompt.c_str(), s.iou, s.precision, s.recall,
                  s.empty, s.frames);
      const double recall_bound = info.name == "fish" ? 0.8 : info.name == "chase" ? 0.6 : 0.98;
      EXPECT_GE(s.precision, 0.99) << info.name << " scale " << scale;
      EXPECT_GE(s.recall, recall_bound) << info.name << " scale " << scale;
      EXPECT_EQ(s.empty, 0) << info.name << " scale " << scale;
    }
  }
}

}  // namespace
}  // namespace laof::flow
