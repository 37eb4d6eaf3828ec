#include "bench/train_bench.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "methods/trainer.h"
#include "nn/rng.h"

namespace laof::bench {
namespace {

methods::BatchSource random_frames(int size) {
  return [size](int64_t step, int shard, int n) {
    nn::CounterRng rng(1234, {static_cast<uint64_t>(step), static_cast<uint64_t>(shard)});
    methods::Batch b;
    for (nn::Tensor* t : {&b.obs_t, &b.obs_t1, &b.flow}) {
      *t = nn::Tensor::empty({n, 3, size, size});
      for (int64_t i = 0; i < t->size(); ++i) (*t)[i] = rng.uniform() - 0.5f;
    }
    return b;
  };
}

bool reset_peak_rss() {
  std::ofstream f("/proc/self/clear_refs");
  if (!f) return false;
  f << "5";
  return static_cast<bool>(f.flush());
}

double peak_rss_mib() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return -1.0;
}

struct Figure {
  methods::Method method;
  float width;
  int batch;
  double pytorch;  // samples/s quoted in issue 2
};

}  // namespace

void run_train_bench(std::ostream& out, bool quick, int threads) {
  const std::vector<Figure> figs = {{methods::Method::kLaof, 1.f, 32, 8.8},
                                    {methods::Method::kLapo, 1.f, 32, 14.4},
                                    {methods::Method::kLaof, 0.25f, 64, 13.0},
                                    {methods::Method::kLapo, 0.25f, 64, 23.0}};
  for (const Figure& f : figs) {
    const bool can_reset = reset_peak_rss();
    methods::LatentActionModel model(methods::ModelConfig::procgen(f.method, f.width));
    methods::TrainConfig cfg;
    cfg.batch_size = f.batch;
    cfg.threads = threads;
    cfg.micro_shards = std::max(1, threads);
    methods::Trainer tr(model, cfg, random_frames(64));
    tr.step();  // warm-up: first-touch allocations
    const int steps = quick ? 2 : 5;
    std::vector<double> times;
    for (int i = 0; i < steps; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      tr.step();
      times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    std::sort(times.begin(), times.end());
    const double med = times[times.size() / 2];
    const double sps = f.batch / med;
    char buf[512];
    std::snprintf(
        buf, sizeof buf,
        "{\"figure\":\"train_step\",\"method\":\"%s\",\"width\":%g,\"batch\":%d,"
        "\"micro_shards\":%d,\"threads\":%d,\"params\":%lld,\"steps\":%d,\"stat\":\"median\","
        "\"s_per_step\":%.4f,\"samples_per_s\":%.2f,"
        "\"pytorch_reference_samples_per_s\":%.1f,\"ratio_to_pytorch\":%.2f,"
        "\"peak_rss_mib\":%.0f}",
        methods::method_name(f.method), f.width, f.batch, cfg.micro_shards, threads,
        static_cast<long long>(model.store().params.total()), steps, med, sps, f.pytorch,
        sps / f.pytorch, can_reset ? peak_rss_mib() : -1.0);
    out << buf << std::endl;
  }
}

}  // namespace laof::bench
