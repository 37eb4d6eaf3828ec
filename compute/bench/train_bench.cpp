#include "bench/train_bench.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <string>
#include <vector>

#include "bench/conv_bench.h"
#include "io/json.h"
#include "methods/trainer.h"
#include "nn/kernels/flops.h"
#include "nn/rng.h"
#include "nn/tensor.h"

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
    for (int i = 0; i < n; ++i) b.actions.push_back(static_cast<int>(rng.uniform_index(9)));
    return b;
  };
}

bool reset_peak_rss() {
  std::ofstream f("/proc/self/clear_refs");
  if (!f) return false;
  f << "5";
  return static_cast<bool>(f.flush());
}

// A "VmHWM:" / "VmRSS:" line of /proc/self/status in MiB; -1 when absent.
double status_mib(const char* key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  const std::string k(key);
  while (std::getline(f, line))
    if (line.rfind(k, 0) == 0) return std::stod(line.substr(k.size())) / 1024.0;
  return -1.0;
}
double peak_rss_mib() {
  return status_mib("VmHWM:");
}

// CPU time of all the process's threads so far: what a step costs in work, less sensitive to
// other tenants of a shared machine than the wall time (but not immune: shared caches).
double process_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

constexpr double kMiB = 1024.0 * 1024.0;

// The memory of one step alone (see the header): measured around each timed step, the
// largest over the timed steps is reported.
struct StepMemory {
  double tensor_peak_mib = 0;  // high-water of live tensor storage during the step
  double vmhwm_mib = -1;       // the process's peak resident set during the step
  double vmhwm_rise_mib = -1;  // that minus the resident set when the step began
};

struct Figure {
  methods::Method method;
  float width;
  int batch;
  double pytorch;            // reference samples/s (see the header); 0: none measured
  int image = 64;            // frame size
  bool regime = false;       // the benchmark regime of deploy/jobs/fish32.textproto (issue 19)
  bool transformer = false;  // the regime with model.backbone st_transformer (issue 18)
};

// The model of the figure: the paper's PROCGEN shapes scaled by width, or the benchmark
// regime's (32 px, IMPALA (16,32,32) with 256 features, U-Net base 8).
methods::ModelConfig model_of(const Figure& f) {
  methods::ModelConfig c = methods::ModelConfig::procgen(f.method, f.width);
  c.image_size = f.image;
  if (f.regime) {
    c.impala_channels = {16, 32, 32};
    c.impala_features = 256;
    c.unet_base = 8;
    c.vq.decay = 0.95f;
    c.vq.restart = 0.1f;
    c.num_actions = 9;
    c.action_ratio = f.method == methods::Method::kSupervised ? 1.f : 0.f;
  }
  // The transformer spec's defaults (model.transformer): patch 8, width 64, 4 heads, depth 2.
  if (f.transformer) c.backbone = methods::Backbone::kStTransformer;
  return c;
}

// "laof/0.25/64/32" (method/width/image/batch); the regime's figures "regime/laof".
std::string label(const Figure& f) {
  char w[16];
  std::snprintf(w, sizeof w, "%g", static_cast<double>(f.width));
  const std::string method = methods::method_name(f.method);
  if (f.regime) return (f.transformer ? "regime_st/" : "regime/") + method;
  return method + "/" + w + "/" + std::to_string(f.image) + "/" + std::to_string(f.batch);
}

}  // namespace

void run_train_bench(std::ostream& out, bool quick, int threads, const std::string& filter,
                     int steps_wanted) {
  // The roofline of this run: the SGEMM rate on the same thread count, measured now.
  const double gemm = sgemm_gflops_median(1024, quick ? 3 : 7, threads);
  const std::vector<Figure> figs = {
      {methods::Method::kLaof, 1.f, 32, 8.8},
      {methods::Method::kLapo, 1.f, 32, 14.4},
      {methods::Method::kLaof, 0.25f, 64, 13.0},
      {methods::Method::kLapo, 0.25f, 64, 23.0},
      // Where the science runs (issue 16): width 1/4 at batch 32, 64 px and 32 px.
      {methods::Method::kLaof, 0.25f, 32, 0.0},
      {methods::Method::kLapo, 0.25f, 32, 0.0},
      {methods::Method::kLaof, 0.25f, 32, 0.0, 32},
      {methods::Method::kLapo, 0.25f, 32, 0.0, 32},
      // The benchmark regime (deploy/jobs/fish32.textproto): a table's stage-1 wall time is
      // steps * s_per_step per run (s_per_1000_steps below), plus the probes.
      {methods::Method::kLapo, 0.25f, 32, 0.0, 32, true},
      {methods::Method::kLaof, 0.25f, 32, 0.0, 32, true},
      {methods::Method::kSupervised, 0.25f, 32, 0.0, 32, true},
      // The same regime with the transformer backbone (issue 18).
      {methods::Method::kLapo, 0.25f, 32, 0.0, 32, true, true},
      {methods::Method::kLaof, 0.25f, 32, 0.0, 32, true, true}};
  for (const Figure& f : figs) {
    if (!filter.empty() && label(f).find(filter) == std::string::npos) continue;
    const bool can_reset = reset_peak_rss();
    methods::LatentActionModel model(model_of(f));
    methods::TrainConfig cfg;
    cfg.batch_size = f.batch;
    cfg.threads = threads;
    cfg.micro_shards = f.regime ? 4 : std::max(1, threads);
    methods::Trainer tr(model, cfg, random_frames(f.image));
    tr.step();  // warm-up: first-touch allocations
    const int steps = steps_wanted > 0 ? steps_wanted : quick ? 2 : 5;
    std::vector<double> times, cpu_times;
    StepMemory mem;
    double figure_peak_mib = -1;  // VmHWM over the whole figure (construction, warm-up, steps)
    nn::kernels::reset_flops();
    for (int i = 0; i < steps; ++i) {
      // Memory bookkeeping outside the timed region: reset both high-water marks, step, read.
      figure_peak_mib = std::max(figure_peak_mib, peak_rss_mib());
      const double rss0 = can_reset && reset_peak_rss() ? status_mib("VmRSS:") : -1.0;
      nn::reset_storage_peak();
      const double c0 = process_cpu_s();
      const auto t0 = std::chrono::steady_clock::now();
      tr.step();
      times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      cpu_times.push_back(process_cpu_s() - c0);
      mem.tensor_peak_mib =
          std::max(mem.tensor_peak_mib, static_cast<double>(nn::storage_bytes().peak) / kMiB);
      if (rss0 >= 0) {
        const double hwm = peak_rss_mib();
        mem.vmhwm_mib = std::max(mem.vmhwm_mib, hwm);
        mem.vmhwm_rise_mib = std::max(mem.vmhwm_rise_mib, hwm - rss0);
      }
    }
    figure_peak_mib = std::max(figure_peak_mib, peak_rss_mib());
    // FLOPs the kernels performed (nn/kernels/flops.h), per sample of one step.
    const double flops_per_sample =
        static_cast<double>(nn::kernels::flops_counted()) / (static_cast<double>(steps) * f.batch);
    std::sort(times.begin(), times.end());
    std::sort(cpu_times.begin(), cpu_times.end());
    const double med = times[times.size() / 2];
    const double cpu_med = cpu_times[cpu_times.size() / 2];
    const double sps = f.batch / med;
    const double gflops = flops_per_sample * sps * 1e-9;
    const io::Json line = {
        {"figure", f.transformer ? "train_step_regime32_st"
                   : f.regime    ? "train_step_regime32"
                                 : "train_step"},
        {"method", methods::method_name(f.method)},
        {"width", io::significant(f.width, 6)},
        {"image", f.image},
        {"batch", f.batch},
        {"micro_shards", cfg.micro_shards},
        {"threads", threads},
        {"params", static_cast<int64_t>(model.store().params.total())},
        {"steps", steps},
        {"stat", "median"},
        {"s_per_step", io::rounded(med, 4)},
        {"cpu_s_per_step", io::rounded(cpu_med, 4)},
        {"s_per_1000_steps", io::rounded(1000.0 * med, 1)},
        {"samples_per_s", io::rounded(sps, 2)},
        {"pytorch_reference_samples_per_s", io::rounded(f.pytorch, 1)},
        {"ratio_to_pytorch", io::rounded(f.pytorch > 0 ? sps / f.pytorch : 0.0, 2)},
        {"gflop_per_sample", io::rounded(flops_per_sample * 1e-9, 3)},
        {"gflops", io::rounded(gflops, 1)},
        {"sgemm_gflops_same_threads", io::rounded(gemm, 1)},
        {"fraction_of_sgemm", io::rounded(gflops / gemm, 3)},
        {"step_tensor_peak_mib", io::rounded(mem.tensor_peak_mib, 1)},
        {"step_vmhwm_mib", io::whole_number(mem.vmhwm_mib)},
        {"step_vmhwm_rise_mib", io::whole_number(mem.vmhwm_rise_mib)},
        {"peak_rss_mib", io::whole_number(can_reset ? figure_peak_mib : -1.0)}};
    out << line.dump() << std::endl;
  }
}

}  // namespace laof::bench
