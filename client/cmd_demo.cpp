// `laof demo`: the README's main job. Until the environment, flow and service issues land it
// runs what exists: a short LAPO-vs-LAOF stage-1 comparison on a synthetic task with a known
// answer (see README "Status").
#include <cstdio>
#include <stdexcept>

#include "commands.h"
#include "methods/synthetic.h"
#include "methods/trainer.h"
#include "nn/rng.h"

namespace laof::cli {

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
    methods::Trainer tr(model, tc, methods::rolling_noise(16, 42));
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
