// `laof bench nn [--quick] [--threads N] [--only conv|train] [--figures TEXT]
// [--steps N]`: learning-core
// benchmark, one JSON object per line.
#include <iostream>
#include <memory>
#include <string>
#include <thread>

#include "bench/conv_bench.h"
#include "bench/train_bench.h"
#include "options.h"

namespace laof::cli {

void add_bench(CLI::App& laof, Command& run) {
  CLI::App& bench = *laof.add_subcommand("bench", "benchmarks, one JSON object per line");
  subcommand_group(bench, run);
  struct Opts {
    bool quick = false;
    int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    std::string only;
    std::string figures;
    int steps = 0;
  };
  auto o = std::make_shared<Opts>();
  CLI::App& nn = *bench.add_subcommand("nn", "learning-core benchmark: convolutions and training");
  nn.add_flag("--quick", o->quick, "a short run");
  nn.add_option("--threads", o->threads, "training threads (default: the CPU count)")
      ->type_name("N")
      ->check(at_least(1));
  nn.add_option("--only", o->only, "only the convolution or the training part (default: both)")
      ->check(CLI::IsMember({"conv", "train"}));
  nn.add_option("--figures", o->figures,
                "only the training figures whose label method/width/image/batch (e.g. "
                "laof/0.25/32/32; the regime's: regime/laof) contains this text")
      ->type_name("TEXT");
  nn.add_option("--steps", o->steps, "timed steps per training figure (default: 2 quick, else 5)")
      ->type_name("N")
      ->check(at_least(1));
  nn.callback([&run, o] {
    run = [o] {
      if (o->only.empty() || o->only == "conv") bench::run_conv_bench(std::cout, o->quick);
      if (o->only.empty() || o->only == "train")
        bench::run_train_bench(std::cout, o->quick, o->threads, o->figures, o->steps);
      return 0;
    };
  });
  add_bench_env(bench, run);
  add_bench_flow(bench, run);
  add_bench_service(bench, run);
  add_bench_features(bench, run);
}

}  // namespace laof::cli
