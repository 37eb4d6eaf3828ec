// `laof bench features DIR --onnx F.onnx [--threads N] [--batch B]` (issue 18): the features
// job's rate against the encoder's own, measured in one run, as one JSON line.
//   encoder_images_per_s  OnnxEncoder::encode on frames already in memory (the dataset's first
//                         file's obs, batches of B, one thread per encoder, N encoders side by
//                         side, as the job runs them), the best of 3 passes
//   job_images_per_s      extract_features on DIR from scratch (reading HDF5, encoding every
//                         frame and flow image, writing the features files), into a scratch
//                         copy of DIR/features that is removed afterwards
//   job_fraction          job / encoder (issue 18's goal: >= 0.9)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <thread>
#include <vector>

#include "commands.h"
#include "data/dataset.h"
#include "features/extract.h"
#include "features/onnx_encoder.h"
#include "io/json.h"
#include "options.h"

namespace laof::cli {
namespace {
namespace fs = std::filesystem;

struct BenchFeaturesOptions {
  std::string dir, onnx;
  int threads = 2, batch = 64;
};

int bench_features(const BenchFeaturesOptions& o) {
  cv::setNumThreads(0);
  const data::Dataset ds = data::Dataset::open(o.dir);
  std::vector<uint8_t> frames;
  int H = 0, W = 0;
  int64_t n = 0;
  for (const data::TrajectoryRef& t : ds.trajectories()) {
    const data::Trajectory tr = ds.read(t, data::kObs);
    frames.insert(frames.end(), tr.obs.begin(), tr.obs.end());
    H = tr.H;
    W = tr.W;
    n += tr.T;
    if (n >= 2048) break;
  }
  if (n == 0) throw std::runtime_error(o.dir + ": no frames");
  // The encoder alone: N encoders side by side, each over all n frames in batches.
  double best = 0;
  for (int pass = 0; pass < 3; ++pass) {
    std::vector<std::unique_ptr<features::OnnxEncoder>> encs;
    for (int i = 0; i < o.threads; ++i)
      encs.push_back(std::make_unique<features::OnnxEncoder>(o.onnx));
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> pool;
    for (int i = 0; i < o.threads; ++i)
      pool.emplace_back([&, i] {
        const size_t frame = static_cast<size_t>(H) * W * 3;
        for (int64_t b = 0; b < n; b += o.batch) {
          const int k = static_cast<int>(std::min<int64_t>(o.batch, n - b));
          encs[static_cast<size_t>(i)]->encode(frames.data() + b * frame, k, H, W, "bench");
        }
      });
    for (std::thread& t : pool) t.join();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    best = std::max(best, static_cast<double>(n) * o.threads / s);
  }
  // The job, from scratch, on a scratch copy of the dataset's features directory.
  const fs::path feat = fs::path(o.dir) / "features";
  const fs::path keep = fs::path(o.dir) / ".features-bench-kept";
  const bool had = fs::exists(feat);
  if (had) fs::rename(feat, keep);
  features::ExtractOptions e;
  e.onnx = o.onnx;
  e.threads = o.threads;
  e.batch = o.batch;
  features::ExtractResult r;
  try {
    r = features::extract_features(o.dir, e);
  } catch (...) {
    fs::remove_all(feat);
    if (had) fs::rename(keep, feat);
    throw;
  }
  fs::remove_all(feat);
  if (had) fs::rename(keep, feat);
  const double job = static_cast<double>(r.frames) / r.seconds;
  const io::Json line = {{"figure", "features_extract"},
                         {"dataset", o.dir},
                         {"encoder", o.onnx},
                         {"threads", o.threads},
                         {"batch", o.batch},
                         {"tokens", r.tokens},
                         {"dim", r.dim},
                         {"images", r.frames},
                         {"encoder_images_per_s", io::rounded(best, 1)},
                         {"job_images_per_s", io::rounded(job, 1)},
                         {"job_fraction", io::rounded(job / best, 3)}};
  std::printf("%s\n", line.dump().c_str());
  return 0;
}
}  // namespace

void add_bench_features(CLI::App& bench, Command& run) {
  auto o = std::make_shared<BenchFeaturesOptions>();
  CLI::App& f = *bench.add_subcommand("features", "the features job against the encoder's rate");
  f.add_option("DIR", o->dir, "a dataset")->required();
  f.add_option("--onnx", o->onnx, "the encoder")->required();
  f.add_option("--threads", o->threads, "encoders side by side")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  f.add_option("--batch", o->batch, "frames per encoder call")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  f.callback([o, &run] { run = [o] { return bench_features(*o); }; });
}

}  // namespace laof::cli
