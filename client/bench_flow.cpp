// `laof bench flow [--quick] [--estimators a,b] [--scale K] [--threads N] [--seconds S]`:
// optical-flow throughput, one JSON object per line, all measured in this run.
//
// The data: a `fish` dataset (compute/envs; synthetic sprites without laof_envs) of 64 px
// frames with 256 px renders stored (obs_render, render scale 4), 4 trajectories per file,
// the job cutting them into parts of 2.
// First the pipeline's other stages, CPU time per frame on one thread (flow_stage: read
// (HDF5 + inflate of obs and obs_render), mask (colour prompt on the render), colour (flow ->
// RGB + bicubic resize; diff: the resize only), write (the output file: copy, deflate of
// obs_of / obs_sam, rename)), with MB/s of the uncompressed bytes read and written.
// Then for each estimator, on the same frames:
//   flow_estimator  the estimator alone: estimate() on every (r_t, r_t+1) pair already in
//                   memory at the render size, frames/s = pairs / seconds (with --threads N,
//                   N instances side by side on the same pairs, wall seconds);
//   flow_pipeline   the whole job (run_flow_job: read the HDF5 file, estimate, colour, mask,
//                   write the outputs and rename) with --threads estimator threads,
//                   frames/s = pairs / wall seconds, and ratio = pipeline / estimator (target
//                   >= 0.9). The job runs a reader, colour threads and a writer beside the
//                   estimator threads: cpu_seconds (of the whole process during the job) shows
//                   what the overlap costs. ceiling: the best ratio this machine allows, when
//                   every stage overlaps perfectly on all cores: the estimator's wall time per
//                   frame over max(that time, (the estimator's CPU time per frame + the other
//                   stages' other_stages_ms_per_frame) / cores). Below 0.9 the target cannot be
//                   met here: the other stages need more CPU than the cores left beside the
//                   estimator (diff, whose estimate is a frame difference, is bound by I/O and
//                   colour this way).
// Each estimator gets as many files as fit in about --seconds (default 4, --quick 1.5) at
// its own speed (at least one file). When the estimator alone took under 2 s, both
// measurements are repeated three times, alternating, and the best of each is reported
// (rounds), so that a burst of other work on a shared machine does not decide the ratio.
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "clock.h"
#include "data/trajectory_file.h"
#include "envs/generate.h"
#include "flow/estimator.h"
#include "flow/flow_file.h"
#include "flow/flow_rgb.h"
#include "flow/job.h"
#include "flow/mask.h"
#include "flow/opencv_threads.h"
#include "flow/pipeline.h"
#include "flow/synthetic.h"
#include "io/json.h"
#include "nn/parallel.h"
#include "options.h"
#include "sys/allocator.h"

namespace laof::cli {
namespace {

namespace fs = std::filesystem;

double cpu_seconds() {
  rusage u{};
  ::getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double thread_cpu() {
  timespec ts{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// "NxN", a square frame size in the bench lines.
std::string size_text(int n) {
  return std::to_string(n) + "x" + std::to_string(n);
}

// Trajectories with obs_render at `scale` x 64 px.
std::vector<data::Trajectory> make_data(int episodes, int steps, int scale, const char** source) {
  std::vector<data::Trajectory> out;
  *source = "fish";
  envs::Knobs k;
  k.render_scale = scale;
  k.max_steps = steps;
  auto env = envs::make_env("fish", k);
  envs::ExpertPolicy expert(0.1, 1);
  for (int e = 0; e < episodes; ++e) {
    out.push_back(envs::record_episode(*env, expert, envs::episode_seed(1, e), true));
  }
  return out;
}

constexpr size_t kPerFile = 4;

int64_t pairs_of(const std::vector<data::Trajectory>& v, size_t n) {
  int64_t p = 0;
  for (size_t i = 0; i < n; ++i) p += v[i].T - 1;
  return p;
}

struct FlowBenchOptions {
  bool quick = false;
  std::vector<std::string> names;
  int scale = 4, threads = 1;
  double budget = -1;
};

int bench_flow(const FlowBenchOptions& opts) {
  const bool quick = opts.quick;
  const std::vector<std::string>& names = opts.names;
  const int scale = opts.scale, threads = opts.threads;
  double budget = opts.budget;
  if (budget <= 0) budget = quick ? 1.5 : 4.0;
  flow::single_threaded_opencv();
  sys::keep_large_allocations();  // before both measurements: the estimator alone gets it too
  const int steps = quick ? 24 : 48, episodes = quick ? 8 : 16;
  const char* source = "";
  const std::vector<data::Trajectory> trajs = make_data(episodes, steps, scale, &source);
  const int R = trajs[0].render_size, S = trajs[0].H;
  const double sigma = 0.01;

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

  // The other stages alone, per frame, one thread, on every file (real outputs: those of
  // dis-ultrafast, computed untimed, so the deflate sees realistic images). CPU time of this
  // thread (CLOCK_THREAD_CPUTIME_ID): what the stage costs the cores, without the waits (the
  // write's fsync) and less disturbed by other processes than wall time.
  double read_ms = 0, mask_ms = 0, colour_ms = 0, resize_ms = 0, write_ms = 0;
  {
    flow::FlowSettings s;
    s.estimator = "dis-ultrafast";
    s.mask = "green";
    s.sigma = sigma;
    s.scale = 0;
    double read_s = 0, colour_s = 0, resize_s = 0, mask_s = 0, write_s = 0;
    double read_mb = 0, write_mb = 0;
    int64_t frames = 0;
    const flow::MaskSpec spec = flow::parse_mask_spec(s.mask);
    flow::FlowPipeline pipe(s);
    for (const std::string& file : files) {
      auto t1 = thread_cpu();
      const flow::SourceInfo src = flow::inspect_source(file);
      const auto got =
          flow::read_for_flow(file, src.groups, 0, static_cast<int>(src.groups.size()), s);
      read_s += thread_cpu() - t1;
      std::vector<flow::TrajectoryFlow> outs;
      for (const data::Trajectory& tr : got) {
        read_mb += 1e-6 * static_cast<double>(tr.obs.size() + tr.obs_render.size());
        const flow::ComputeFrames cf(tr, 0);
        for (int t = 0; t + 1 < tr.T; ++t) {
          const cv::Mat flow = pipe.estimate(cf.frame(t), cf.frame(t + 1), cv::Mat());
          const cv::Mat diff =
              flow::make_estimator("diff")->estimate({cf.frame(t), cf.frame(t + 1), cv::Mat()});
          t1 = thread_cpu();
          const cv::Mat rgb = flow::flow_to_rgb_stored(flow, sigma, cv::Size(S, S));
          colour_s += thread_cpu() - t1;
          t1 = thread_cpu();
          (void)flow::resize_rgb_bicubic(diff, cv::Size(S, S));
          resize_s += thread_cpu() - t1;
          t1 = thread_cpu();
          const flow::MaskResult m = flow::step_mask(spec, tr, cf, t);
          (void)flow::apply_mask(rgb, m.mask);
          mask_s += thread_cpu() - t1;
          ++frames;
        }
        outs.push_back(pipe.run(tr));
        write_mb += 2e-6 * static_cast<double>(outs.back().obs_of.size());
      }
      const fs::path tmp = root / "stage.hdf5";
      fs::copy_file(file, tmp, fs::copy_options::overwrite_existing);
      flow::SourceInfo tsrc = flow::inspect_source(tmp.string());
      t1 = thread_cpu();
      flow::write_flow_outputs(
          tsrc, [&](size_t i) -> const flow::TrajectoryFlow& { return outs[i]; }, {{"bench", "1"}});
      write_s += thread_cpu() - t1;
    }
    const double nf = static_cast<double>(frames);
    read_ms = 1e3 * read_s / nf;
    mask_ms = 1e3 * mask_s / nf;
    colour_ms = 1e3 * colour_s / nf;
    resize_ms = 1e3 * resize_s / nf;
    write_ms = 1e3 * write_s / nf;
    struct Row {
      const char* stage;
      double ms, mb_per_s;
    };
    for (const Row& r : {Row{"read", read_ms, read_mb / read_s}, Row{"mask", mask_ms, 0},
                         Row{"colour", colour_ms, 0}, Row{"colour_diff", resize_ms, 0},
                         Row{"write", write_ms, write_mb / write_s}}) {
      io::Json line = {{"figure", "flow_stage"},
                       {"stage", r.stage},
                       {"compute", size_text(R)},
                       {"frames", frames},
                       {"cpu_ms_per_frame", io::rounded(r.ms, 4)}};
      if (r.mb_per_s > 0) line["uncompressed_mb_per_cpu_s"] = io::whole_number(r.mb_per_s);
      io::print_line(line);
    }
  }
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));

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
    // The same thread count as the job: `threads` instances side by side, wall time.
    auto alone = [&]() {
      const auto t0 = Clock::now();
      nn::parallel_for(threads, threads, [&](int w) {
        auto e = flow::make_estimator(n);
        for (size_t i = static_cast<size_t>(w); i < used; i += static_cast<size_t>(threads)) {
          const data::Trajectory& tr = trajs[i];
          const flow::ComputeFrames cf(tr, 0);
          for (int t = 0; t + 1 < tr.T; ++t)
            (void)e->estimate({cf.frame(t), cf.frame(t + 1), flow::gt_flow_view(tr, t)});
        }
      });
      return since(t0);
    };
    // Short measurements are repeated (alone, job, alone, job, ...) and the best of each kept,
    // so that a burst of other work on a shared machine does not decide the ratio.
    const int rounds = est_s < 2.0 ? 3 : 1;
    if (threads > 1) est_s = alone();
    for (int r = 1; r < rounds; ++r) est_s = std::min(est_s, alone());
    const double est_fps = static_cast<double>(pairs) / est_s;
    // The members both lines of this estimator start with.
    auto line = [&](const char* figure) {
      return io::Json{{"figure", figure},        {"estimator", n},         {"data", source},
                      {"compute", size_text(R)}, {"stored", size_text(S)}, {"threads", threads},
                      {"rounds", rounds}};
    };
    io::Json alone_line = line("flow_estimator");
    alone_line["pairs"] = pairs;
    alone_line["seconds"] = io::rounded(est_s, 3);
    alone_line["frames_per_s"] = io::rounded(est_fps, 1);
    io::print_line(alone_line);
    // 2. the whole job on the same trajectories (hard links: the job renames over them)
    used = std::min(trajs.size(), (used + kPerFile - 1) / kPerFile * kPerFile);  // whole files
    pairs = pairs_of(trajs, used);
    flow::JobOptions o;
    o.settings.estimator = n;
    o.settings.mask = "green";
    o.settings.sigma = sigma;
    o.settings.scale = 0;
    o.threads = threads;
    o.chunk = 2;
    double job_s = 1e300, job_cpu = 0;
    for (int r = 0; r < rounds; ++r) {
      const fs::path dir = root / (n + "-" + std::to_string(r));
      fs::create_directories(dir);
      for (size_t e = 0; e * kPerFile < used; ++e)
        fs::create_hard_link(files[e], dir / fs::path(files[e]).filename());
      const auto t0 = Clock::now();
      const double cpu0 = cpu_seconds();
      const flow::JobReport rep = flow::run_flow_job(dir.string(), o);
      const double sec = since(t0), cpu = cpu_seconds() - cpu0;
      if (!rep.failed.empty()) throw std::runtime_error(rep.failed[0].second);
      if (sec < job_s) job_s = sec, job_cpu = cpu;
      fs::remove_all(dir);
    }
    const double job_fps = static_cast<double>(pairs_of(trajs, used)) / job_s;
    // the best ratio possible here: all stages overlapped perfectly on all cores
    const double est_ms = 1e3 / est_fps;  // wall per frame, `threads` threads
    const double est_cpu_ms = est_ms * std::min(threads, cores);  // CPU per frame
    const double other_ms = read_ms + mask_ms + (n == "diff" ? resize_ms : colour_ms) + write_ms;
    const double best_ms = std::max(est_ms, (est_cpu_ms + other_ms) / cores);
    io::Json job_line = line("flow_pipeline");
    job_line["cores"] = cores;
    job_line["files"] = (used + kPerFile - 1) / kPerFile;
    job_line["pairs"] = pairs_of(trajs, used);
    job_line["seconds"] = io::rounded(job_s, 3);
    job_line["cpu_seconds"] = io::rounded(job_cpu, 3);
    job_line["frames_per_s"] = io::rounded(job_fps, 1);
    job_line["ratio"] = io::rounded(job_fps / est_fps, 3);
    job_line["target"] = 0.9;
    job_line["other_stages_ms_per_frame"] = io::rounded(other_ms, 3);
    job_line["ceiling"] = io::rounded(std::min(1.0, est_ms / best_ms), 3);
    io::print_line(job_line);
  }
  fs::remove_all(root);
  return 0;
}

}  // namespace

void add_bench_flow(CLI::App& bench, Command& run) {
  auto o = std::make_shared<FlowBenchOptions>();
  o->names = flow::real_estimator_names();
  o->names.push_back("diff");
  CLI::App& f = *bench.add_subcommand("flow", "optical-flow throughput (estimator and pipeline)");
  f.add_flag("--quick", o->quick, "a short run");
  f.add_option("--estimators", o->names, "comma-separated estimators")->delimiter(',');
  f.add_option("--scale", o->scale, "render scale of the frames (64 px x K)")
      ->type_name("K")
      ->check(CLI::Range(1, 8));
  f.add_option("--threads", o->threads, "estimator threads")->type_name("N")->check(at_least(1));
  f.add_option("--seconds", o->budget,
               "time per estimator, about (default 4, --quick 1.5; <= 0: the default)")
      ->type_name("S")
      ->default_str("");
  f.callback([&run, o] { run = [o] { return bench_flow(*o); }; });
}

}  // namespace laof::cli
