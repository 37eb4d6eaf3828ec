// `laof bench nn [--quick] [--threads N]`: learning-core benchmark, one JSON object per line.
#include <iostream>
#include <stdexcept>
#include <string>
#include <thread>

#include "bench/conv_bench.h"
#include "bench/train_bench.h"
#include "commands.h"

namespace laof::cli {

int cmd_bench(const Args& args) {
  const std::string what = args.empty() ? "" : args[0];
  const Args rest(args.begin() + (args.empty() ? 0 : 1), args.end());
  if (what == "env") return bench_env(rest);
  if (what == "flow") return bench_flow(rest);
  if (what == "service") return bench_service(rest);
  if (what != "nn")
    throw std::invalid_argument(
        "usage: laof bench nn [--quick] [--threads N] [--only conv|train] | env | flow | service");
  bool quick = false;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::string only;
  for (size_t i = 1; i < args.size(); ++i) {
    if (args[i] == "--quick") {
      quick = true;
    } else if (args[i] == "--threads" && i + 1 < args.size()) {
      threads = std::stoi(args[++i]);
      if (threads <= 0) throw std::invalid_argument("--threads must be positive");
    } else if (args[i] == "--only" && i + 1 < args.size()) {
      only = args[++i];
      if (only != "conv" && only != "train") throw std::invalid_argument("--only conv|train");
    } else {
      throw std::invalid_argument("laof bench nn: unknown option '" + args[i] + "'");
    }
  }
  if (only.empty() || only == "conv") bench::run_conv_bench(std::cout, quick);
  if (only.empty() || only == "train") bench::run_train_bench(std::cout, quick, threads);
  return 0;
}

}  // namespace laof::cli
