// `laof demo`: the README's main job. Until the environment, flow and service issues land it
// runs what exists: a short LAPO-vs-LAOF stage-1 comparison on a synthetic task with a known
// answer (see README "Status").
#include <cstdio>
#include <stdexcept>

#include "commands.h"
#include "methods/trainer.h"
#include "nn/rng.h"

namespace laof::cli {
namespace {

// o_t+1 = o_t rolled by one pixel in one of four directions (the hidden action); the flow
// target is the action's colour. Frames are noise, so only motion identifies the action.
methods::BatchSource rolling_noise(int s, uint64_t seed) {
  return [s, seed](int64_t step, int shard, int n) {
    nn::CounterRng rng(seed, {static_cast<uint64_t>(step), static_cast<uint64_t>(shard)});
    methods::Batch b;
    b.obs_t = nn::Tensor::empty({n, 3, s, s});
    b.obs_t1 = nn::Tensor::empty({n, 3, s, s});
    b.flow = nn::Tensor::empty({n, 3, s, s});
    const int dy[4] = {-1, 1, 0, 0}, dx[4] = {0, 0, -1, 1};
    const float colour[4][3] = {
        {0.4f, -0.4f, 0.f}, {-0.4f, 0.4f, 0.f}, {0.f, 0.4f, -0.4f}, {0.4f, 0.f, 0.4f}};
    for (int i = 0; i < n; ++i) {
      const int a = static_cast<int>(rng.uniform_index(4));
      const int64_t base = static_cast<int64_t>(i) * 3 * s * s;
      for (int j = 0; j < 3 * s * s; ++j) b.obs_t[base + j] = rng.uniform() - 0.5f;
      for (int c = 0; c < 3; ++c)
        for (int y = 0; y < s; ++y)
          for (int x = 0; x < s; ++x) {
            const int64_t o = base + (static_cast<int64_t>(c) * s + y) * s + x;
            b.obs_t1[o] = b.obs_t[base + (static_cast<int64_t>(c) * s + (y - dy[a] + s) % s) * s +
                                  (x - dx[a] + s) % s];
            b.flow[o] = colour[a][c];
          }
    }
    return b;
  };
}

}  // namespace

int cmd_demo(const Args& args) {
  int steps = 200;
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--steps" && i + 1 < args.size()) {
      steps = std::stoi(args[++i]);
      if (steps <= 0) throw std::invalid_argument("--steps must be positive");
    } else {
      throw std::invalid_argument("laof demo: unknown option '" + args[i] + "'");
    }
  }
  std::printf(
      "laof demo (foundation stage): stage-1 training of LAPO and LAOF on a synthetic\n"
      "task whose frames are noise rolled one pixel by a hidden action. The environments,\n"
      "flow estimators, DDS service and the full demo of issue 7 are not built yet.\n\n");
  for (methods::Method m : {methods::Method::kLapo, methods::Method::kLaof}) {
    methods::ModelConfig mc;
    mc.method = m;
    mc.image_size = 16;
    mc.impala_channels = {8, 16, 16};
    mc.impala_features = 64;
    mc.unet_base = 8;
    methods::LatentActionModel model(mc);
    methods::TrainConfig tc;
    tc.batch_size = 32;
    tc.micro_shards = 2;
    tc.schedule = nn::LrSchedule{2e-3f, 10, steps, 0.1f, 0.1f};
    methods::Trainer tr(model, tc, rolling_noise(16, 42));
    methods::StepMetrics last;
    for (int s = 0; s < steps; ++s) {
      last = tr.step();
      if (s % 50 == 0 || s + 1 == steps)
        std::printf(
            "  %-4s step %4d/%d  loss %.4f  fdm %.4f  vq %.5f  flow %.4f  perplexity %.2f\n",
            methods::method_name(m), s + 1, steps, last.loss, last.fdm, last.vq, last.flow,
            last.perplexity);
    }
  }
  std::printf(
      "\nThe flow loss of LAOF falls below 0.1 (the best a decoder that ignores the latent\n"
      "can do) only if the latent action carries the hidden action.\n");
  return 0;
}

}  // namespace laof::cli
