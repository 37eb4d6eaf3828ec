// `laof bench flow [--quick] [--estimators a,b] [--scale K] [--threads N] [--seconds S]`:
// optical-flow throughput, one JSON object per line, all measured in this run.
//
// The data: a `fish` dataset (compute/envs; synthetic sprites without laof_envs) of 64 px
// frames with 256 px renders stored (obs_render, render scale 4), 4 trajectories per file,
// the job cutting them into parts of 2.
// For each estimator, on the same frames:
//   flow_estimator  the estimator alone: estimate() on every (r_t, r_t+1) pair already in
//                   memory at the render size, frames/s = pairs / seconds;
//   flow_pipeline   the whole job (run_flow_job: read the HDF5 file, estimate, colour, mask,
//                   write the outputs and rename), frames/s = pairs / wall seconds, and
//                   ratio = pipeline / estimator (target >= 0.9). The job runs a reader and
//                   a writer thread beside its --threads compute threads: cpu_seconds (of
//                   the whole process during the job) shows what the overlap costs;
//   flow_stage      the pipeline's other stages timed alone per frame (read, colour + resize,
//                   mask, write), to see where a missing 10 % goes.
// Each estimator gets as many files as fit in about --seconds (default 4, --quick 1.5) at
// its own speed (at least one file).
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "flow/estimator.h"
#include "flow/flow_rgb.h"
#include "flow/mask.h"
#include "flow/opencv_threads.h"
#include "flow/pipeline.h"
#include "flow/synthetic.h"
#if LAOF_FLOW_HAVE_DATA
#include "data/trajectory_file.h"
#include "flow/flow_file.h"
#include "flow/job.h"
#endif
#if LAOF_FLOW_HAVE_ENVS
#include "envs/generate.h"
#endif

namespace laof::cli {
namespace {

using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

double cpu_seconds() {
  rusage u{};
  ::getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == ',') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

// Trajectories with obs_render at `scale` x 64 px.
std::vector<data::Trajectory> make_data(int episodes, int steps, int scale, const char** source) {
  std::vector<data::Trajectory> out;
#if LAOF_FLOW_HAVE_ENVS
  *source = "fish";
  envs::Knobs k;
  k.render_scale = scale;
  k.max_steps = steps;
  auto env = envs::make_env("fish", k);
  envs::ExpertPolicy expert(0.1, 1);
  for (int e = 0; e < episodes; ++e) {
    out.push_back(envs::record_episode(*env, expert, envs::episode_seed(1, e), true));
  }
#else
  *source = "synthetic";
  for (int e = 0; e < episodes; ++e) {
    flow::SyntheticOptions o;
    o.seed = static_cast<uint64_t>(e + 1);
    o.scale = scale;
    o.T = steps;
    std::vector<cv::Mat> render;
    data::Trajectory tr = flow::make_synthetic_trajectory(o, &render);
    tr.render_size = o.size * scale;
    for (const cv::Mat& r : render)
      tr.obs_render.insert(tr.obs_render.end(), r.datastart, r.dataend);
    out.push_back(std::move(tr));
  }
#endif
  return out;
}

constexpr size_t kPerFile = 4;

int64_t pairs_of(const std::vector<data::Trajectory>& v, size_t n) {
  int64_t p = 0;
  for (size_t i = 0; i < n; ++i) p += v[i].T - 1;
  return p;
}

}  // namespace

int bench_flow(const Args& args) {
  bool quick = false;
  std::vector<std::string> names = flow::real_estimator_names();
  names.push_back("diff");
  int scale = 4, threads = 1;
  double budget = -1;
  for (size_t i = 0; i < args.size(); ++i) {
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) throw std::invalid_argument(args[i] + " needs a value");
      return args[++i];
    };
    if (args[i] == "--quick") {
      quick = true;
    } else if (args[i] == "--estimators") {
      names = split_list(value());
    } else if (args[i] == "--scale") {
      scale = std::stoi(value());
    } else if (args[i] == "--threads") {
      threads = std::stoi(value());
    } else if (args[i] == "--seconds") {
      budget = std::stod(value());
    } else {
      throw std::invalid_argument(
          "usage: laof bench flow [--quick] [--estimators a,b] [--scale K] [--threads N] "
          "[--seconds S]");
    }
  }
  if (scale < 1 || scale > 8 || threads < 1) throw std::invalid_argument("bad --scale / --threads");
  if (budget <= 0) budget = quick ? 1.5 : 4.0;
  flow::single_threaded_opencv();
  const int steps = quick ? 24 : 48, episodes = quick ? 8 : 16;
  const char* source = "";
  const std::vector<data::Trajectory> trajs = make_data(episodes, steps, scale, &source);
  const int R = trajs[0].render_size, S = trajs[0].H;
  const double sigma = 0.01;

#if LAOF_FLOW_HAVE_DATA
  const fs::path root =
      fs::temp_directory_path() / ("laof_bench_flow_" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root / "all");
  std::vector<std::string> files;
  for (size_t e = 0; e < trajs.size(); e += kPerFile) {
    char name[64];
    std::snprintf(name, sizeof name, "train-%05zu.hdf5", e / kPerFile);
    files.push_back((root / "all" / name).string());
    const auto last = trajs.begin() + static_cast<long>(std::min(trajs.size(), e + kPerFile));
    data::write_trajectory_file(
        files.back(), {{"env", source}},
        std::vector<data::Trajectory>(trajs.begin() + static_cast<long>(e), last));
  }
#endif

  for (const std::string& n : names) {
    auto est = flow::make_estimator(n);
    // 1. the estimator alone; pick how many trajectories fit the budget
    size_t used = 0;
    double est_s = 0;
    int64_t pairs = 0;
    for (; used < trajs.size() && (used < kPerFile || est_s < budget); ++used) {
      const data::Trajectory& tr = trajs[used];
      std::vector<cv::Mat> frames;
      const flow::ComputeFrames cf(tr, 0);
      for (int t = 0; t < tr.T; ++t) frames.push_back(cf.frame(t));
      for (int t = 0; t + 1 < tr.T; ++t) {
        const auto t0 = Clock::now();
        (void)est->estimate({frames[static_cast<size_t>(t)], frames[static_cast<size_t>(t + 1)],
                             flow::gt_flow_view(tr, t)});
        est_s += since(t0);
        ++pairs;
      }
    }
    const double est_fps = static_cast<double>(pairs) / est_s;
    std::printf(
        "{\"figure\":\"flow_estimator\",\"estimator\":\"%s\",\"data\":\"%s\",\"compute\":\"%dx%d\","
        "\"stored\":\"%dx%d\",\"threads\":1,\"pairs\":%lld,\"seconds\":%.3f,\"frames_per_s\":%.1f}"
        "\n",
        n.c_str(), source, R, R, S, S, static_cast<long long>(pairs), est_s, est_fps);
    std::fflush(stdout);
#if LAOF_FLOW_HAVE_DATA
    // 2. the whole job on the same trajectories (hard links: the job renames over them)
    used = std::min(trajs.size(), (used + kPerFile - 1) / kPerFile * kPerFile);  // whole files
    pairs = pairs_of(trajs, used);
    const fs::path dir = root / n;
    fs::create_directories(dir);
    for (size_t e = 0; e * kPerFile < used; ++e)
      fs::create_hard_link(files[e], dir / fs::path(files[e]).filename());
    flow::JobOptions o;
    o.settings.estimator = n;
    o.settings.mask = "green";
    o.settings.sigma = sigma;
    o.settings.scale = 0;
    o.threads = threads;
    o.chunk = 2;
    const auto t0 = Clock::now();
    const double cpu0 = cpu_seconds();
    const flow::JobReport rep = flow::run_flow_job(dir.string(), o);
    const double job_s = since(t0), job_cpu = cpu_seconds() - cpu0;
    if (!rep.failed.empty()) throw std::runtime_error(rep.failed[0].second);
    const double job_fps = static_cast<double>(pairs_of(trajs, used)) / job_s;
    std::printf(
        "{\"figure\":\"flow_pipeline\",\"estimator\":\"%s\",\"data\":\"%s\",\"compute\":\"%dx%d\","
        "\"stored\":\"%dx%d\",\"threads\":%d,\"files\":%zu,\"pairs\":%lld,\"seconds\":%.3f,"
        "\"cpu_seconds\":%.3f,\"frames_per_s\":%.1f,\"ratio\":%.3f,\"target\":0.9}\n",
        n.c_str(), source, R, R, S, S, threads, (used + kPerFile - 1) / kPerFile,
        static_cast<long long>(pairs_of(trajs, used)), job_s, job_cpu, job_fps, job_fps / est_fps);
    std::fflush(stdout);
    // 3. the other stages alone, per frame
    if (n == names.front()) {
      const flow::FlowSettings& s = o.settings;
      double read_s = 0, colour_s = 0, mask_s = 0, write_s = 0;
      int64_t frames = 0;
      const flow::MaskSpec spec = flow::parse_mask_spec("green");
      auto est2 = flow::make_estimator("dis-ultrafast");
      for (size_t e = 0; e * kPerFile < used; ++e) {
        auto t1 = Clock::now();
        const flow::SourceInfo src = flow::inspect_source(files[e]);
        const auto got =
            flow::read_for_flow(files[e], src.groups, 0, static_cast<int>(src.groups.size()), s);
        read_s += since(t1);
        for (const data::Trajectory& tr : got) {
          const flow::ComputeFrames cf(tr, 0);
          const cv::Mat flow = est2->estimate({cf.frame(0), cf.frame(1), cv::Mat()});
          for (int t = 0; t + 1 < tr.T; ++t) {
            t1 = Clock::now();
            const cv::Mat rgb = flow::flow_to_rgb_stored(flow, sigma, cv::Size(S, S));
            colour_s += since(t1);
            t1 = Clock::now();
            const flow::MaskResult m = flow::step_mask(spec, tr, cf, t);
            (void)flow::apply_mask(rgb, m.mask);
            mask_s += since(t1);
            ++frames;
          }
        }
        std::vector<flow::TrajectoryFlow> outs;
        for (const data::Trajectory& tr : got) {
          flow::TrajectoryFlow out;
          out.obs_of.assign(static_cast<size_t>(tr.T) * tr.frame_bytes(), 0);
          out.obs_sam = out.obs_of;
          out.mask_nums.assign(static_cast<size_t>(tr.T), 1);
          outs.push_back(std::move(out));
        }
        const fs::path tmp = root / "stage.hdf5";
        fs::copy_file(files[e], tmp, fs::copy_options::overwrite_existing);
        flow::SourceInfo tsrc = flow::inspect_source(tmp.string());
        t1 = Clock::now();
        flow::write_flow_outputs(tsrc,
                                 [&](size_t i) -> const flow::TrajectoryFlow& { return outs[i]; },
                                 {{"bench", "1"}});
        write_s += since(t1);
      }
      for (const auto& [stage, sec] : {std::pair<const char*, double>{"read", read_s},
                                       {"colour", colour_s},
                                       {"mask", mask_s},
                                       {"write", write_s}})
        std::printf(
            "{\"figure\":\"flow_stage\",\"stage\":\"%s\",\"compute\":\"%dx%d\",\"frames\":%lld,"
            "\"ms_per_frame\":%.4f}\n",
            stage, R, R, static_cast<long long>(frames), 1e3 * sec / static_cast<double>(frames));
      std::fflush(stdout);
    }
#endif
  }
#if LAOF_FLOW_HAVE_DATA
  fs::remove_all(root);
#endif
  return 0;
}

}  // namespace laof::cli
