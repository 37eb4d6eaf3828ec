// `laof flow extract|eval|show`: optical-flow pseudo-labels (compute/flow, issue 4).
//
//   laof flow extract DIR|FILE --estimator NAME --mask SPEC --sigma S [--scale K] [--threads N]
//   laof flow eval DIR|FILE [--estimators a,b|all] [--scale K] [--trajectories N] [--steps N]
//   laof flow show DIR|FILE|--synthetic --out X.png [--traj N] [--t0 T] [--steps N] ...
// `laof flow SUBCOMMAND --help` lists the options.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "envs/tasks.h"
#include "flow/eval.h"
#include "flow/flow_rgb.h"
#include "flow/job.h"
#include "flow/mask.h"
#include "flow/opencv_threads.h"
#include "flow/pipeline.h"
#include "flow/strip.h"
#include "flow/synthetic.h"
#include "options.h"
#include "sys/allocator.h"

namespace laof::cli {
namespace {

// The lines every `laof flow` help ends with.
const char kFlowFooter[] =
    "estimators: dis-ultrafast dis-fast dis-medium farneback tvl1 oracle diff\n"
    "mask SPEC:  none | gt | a colour prompt (\"green\", \"purple\", \"orange-white\", ...)";

// The environment a dataset was generated from ("" when unknown).
std::string dataset_env([[maybe_unused]] const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path m = fs::is_directory(path, ec)
                         ? fs::path(path) / data::kManifestName
                         : fs::path(path).parent_path() / data::kManifestName;
  if (fs::exists(m, ec)) return data::read_manifest(m.string()).env;
  return "";
}

// Defaults from the task (envs/tasks.h) when the options are not given.
void task_defaults([[maybe_unused]] const std::string& env, bool& have_mask, std::string& mask,
                   bool& have_sigma, double& sigma) {
  if (env.empty()) return;
  try {
    const auto& info = envs::task_info(env);
    if (!have_mask) {
      mask = info.agent_prompt;
      have_mask = true;
    }
    if (!have_sigma) {
      sigma = info.flow_sigma;
      have_sigma = true;
    }
  } catch (const std::invalid_argument&) {
  }
}

// Trajectories of a dataset in order (files in dataset_files order, groups in numeric order),
// at most `limit` of them (0: all), with the given fields.
std::vector<data::Trajectory> read_trajectories(const std::string& path, int first, int limit,
                                                unsigned fields) {
  std::vector<data::Trajectory> out;
  int index = 0;
  for (const std::string& file : flow::dataset_files(path)) {
    const data::TrajectoryFileReader r(file);
    for (const std::string& g : r.groups()) {
      if (index++ < first) continue;
      out.push_back(r.read(g, fields));
      if (limit > 0 && static_cast<int>(out.size()) >= limit) return out;
    }
  }
  return out;
}

struct ExtractOptions {
  std::string dir;
  flow::JobOptions job;
  bool have_mask = false, have_sigma = false;
};

int flow_extract(ExtractOptions e) {
  const std::string& dir = e.dir;
  flow::JobOptions& o = e.job;
  bool &have_mask = e.have_mask, &have_sigma = e.have_sigma;
  task_defaults(dataset_env(dir), have_mask, o.settings.mask, have_sigma, o.settings.sigma);
  if (!have_sigma)
    throw std::invalid_argument(
        "laof flow extract: --sigma is required (no task known for this dataset)");
  o.settings.validate();
  o.log = [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); };
  std::fprintf(stderr, "laof flow extract %s: %s, %d thread(s)\n", dir.c_str(),
               o.settings.describe().c_str(), o.threads);
  sys::keep_large_allocations();
  const flow::JobReport r = flow::run_flow_job(dir, o);
  std::printf(
      "files %d: written %d, already finished %d, failed %zu; trajectories computed %lld "
      "(%lld frames) in %.1f s (%.0f frames/s); parts computed %lld, reused %lld\n",
      r.files, r.written, r.skipped, r.failed.size(), static_cast<long long>(r.trajectories),
      static_cast<long long>(r.frames), r.seconds,
      r.seconds > 0 ? static_cast<double>(r.frames) / r.seconds : 0.0,
      static_cast<long long>(r.parts_computed), static_cast<long long>(r.parts_reused));
  for (const auto& [file, msg] : r.failed)
    std::fprintf(stderr, "FAILED %s: %s\n", file.c_str(), msg.c_str());
  return r.failed.empty() ? 0 : 1;
}

struct EvalOptions {
  std::string path;
  bool synthetic = false;
  std::vector<std::string> names = flow::real_estimator_names();
  int scale = -1, limit = 8, steps = 0;
  std::string mask;
};

int flow_eval(const EvalOptions& e) {
  if (e.synthetic == !e.path.empty())
    throw std::invalid_argument("laof flow eval: give DIR|FILE or --synthetic");
  const bool synthetic = e.synthetic;
  const std::vector<std::string> names =
      e.names == std::vector<std::string>{"all"} ? flow::estimator_names() : e.names;
  const int scale = e.scale, limit = e.limit, steps = e.steps;
  const std::string& mask = e.mask;
  flow::single_threaded_opencv();
  std::vector<data::Trajectory> trajs;
  if (synthetic) {
    for (int k = 0; k < std::max(1, limit); ++k) {
      flow::SyntheticOptions o;
      o.seed = static_cast<uint64_t>(k + 1);
      o.scale = scale > 0 ? scale : 4;
      o.T = 8;
      std::vector<cv::Mat> render;
      data::Trajectory tr = flow::make_synthetic_trajectory(o, &render);
      tr.render_size = o.size * o.scale;
      for (const cv::Mat& r : render)
        tr.obs_render.insert(tr.obs_render.end(), r.datastart, r.dataend);
      trajs.push_back(std::move(tr));
    }
  } else {
    trajs = read_trajectories(e.path, 0, limit,
                              data::kObs | data::kGtFlow | data::kGtMask | data::kObsRender);
  }
  if (trajs.empty()) throw std::runtime_error("laof flow eval: no trajectories");
  if (steps > 0)
    for (auto& t : trajs) {
      // keep the first `steps` + 1 frames (steps flow pairs)
      const int T = std::min(t.T, steps + 1);
      const size_t hw = static_cast<size_t>(t.H) * t.W;
      t.obs.resize(static_cast<size_t>(T) * hw * 3);
      if (!t.gt_flow.empty()) t.gt_flow.resize(static_cast<size_t>(T) * hw * 2);
      if (!t.gt_mask.empty()) t.gt_mask.resize(static_cast<size_t>(T) * hw);
      if (!t.obs_render.empty())
        t.obs_render.resize(static_cast<size_t>(T) * t.render_size * t.render_size * 3);
      t.T = T;
    }
  const bool has_render = trajs[0].render_size > 0;
  const int render_scale = scale > 0 ? scale : (has_render ? 0 : 4);
  int64_t frames = 0;
  for (const auto& t : trajs) frames += t.T - 1;
  std::printf("%zu trajectories, %lld flow pairs, stored %dx%d, render %s\n", trajs.size(),
              static_cast<long long>(frames), trajs[0].W, trajs[0].H,
              has_render && scale <= 0 ? "obs_render"
                                       : ("upsampled x" + std::to_string(render_scale)).c_str());
  std::vector<flow::EvalResult> rows;
  for (const std::string& n : names) {
    for (int s : {1, render_scale}) {
      auto est = flow::make_estimator(n);
      flow::EvalResult r;
      r.estimator = n;
      r.scale = s;
      for (const auto& t : trajs) flow::evaluate_trajectory(*est, t, s, r);
      rows.push_back(r);
      if (n == "oracle") break;  // the oracle has one size: the stored one
    }
  }
  std::printf("%s", flow::format_eval_table(rows).c_str());
  std::printf("(EPE in stored pixels; AE in degrees; frames/s of the estimator alone, 1 thread)\n");
  if (!mask.empty()) {
    const flow::MaskSpec spec = flow::parse_mask_spec(mask);
    int64_t inter = 0, uni = 0, pred = 0, truth = 0, n = 0;
    double comps = 0;
    for (const auto& t : trajs) {
      if (t.gt_mask.empty()) throw std::runtime_error("laof flow eval --mask: no gt_mask");
      const flow::ComputeFrames renders(t, 0);  // obs_render when stored, as the job does
      for (int k = 0; k < t.T; ++k) {
        const flow::MaskResult m = flow::step_mask(spec, t, renders, k);
        const cv::Mat g = flow::gt_mask_view(t, k) != 0, p = m.mask != 0;
        inter += cv::countNonZero(g & p);
        uni += cv::countNonZero(g | p);
        pred += cv::countNonZero(p);
        truth += cv::countNonZero(g);
        comps += m.components;
        ++n;
      }
    }
    std::printf(
        "mask '%s' vs gt_mask: IoU %.3f precision %.3f recall %.3f, mean mask_nums %.2f (%lld "
        "frames)\n",
        mask.c_str(), uni ? static_cast<double>(inter) / static_cast<double>(uni) : 1.0,
        pred ? static_cast<double>(inter) / static_cast<double>(pred) : 1.0,
        truth ? static_cast<double>(inter) / static_cast<double>(truth) : 1.0,
        n ? comps / static_cast<double>(n) : 0.0, static_cast<long long>(n));
  }
  return 0;
}

struct ShowOptions {
  std::string path;
  bool synthetic = false;
  std::string out;
  int traj = 0, t0 = 0, steps = 8, zoom = 3;
  flow::FlowSettings s;
  bool compute = false, have_mask = false, have_sigma = false;
};

int flow_show(ShowOptions e) {
  if (e.synthetic == !e.path.empty())
    throw std::invalid_argument("laof flow show: give DIR|FILE or --synthetic");
  const bool synthetic = e.synthetic;
  const std::string& out = e.out;
  const int traj = e.traj, t0 = e.t0, steps = e.steps, zoom = e.zoom;
  flow::FlowSettings& s = e.s;
  bool &compute = e.compute, &have_mask = e.have_mask, &have_sigma = e.have_sigma;
  flow::single_threaded_opencv();
  data::Trajectory tr;
  if (synthetic) {
    flow::SyntheticOptions o;
    o.seed = static_cast<uint64_t>(traj + 1);
    o.T = std::max(2, t0 + steps + 1);
    tr = flow::make_synthetic_trajectory(o);
    compute = true;
    if (!have_mask) s.mask = "green";
    have_mask = true;
  } else {
    const std::string& path = e.path;
    auto v = read_trajectories(path, traj, 1, data::kAllFields);
    if (v.empty()) throw std::runtime_error(path + ": no trajectory " + std::to_string(traj));
    tr = std::move(v[0]);
    task_defaults(dataset_env(path), have_mask, s.mask, have_sigma, s.sigma);
    if (!compute && tr.obs_of.empty()) compute = true;
    if (!have_sigma && !compute) {
      // the sigma the stored flow was made with, for the gt-flow row
      const auto files = flow::dataset_files(path);
      const auto attrs = data::TrajectoryFileReader(files[0]).attributes();
      if (attrs.count("flow_sigma") && !CLI::detail::lexical_cast(attrs.at("flow_sigma"), s.sigma))
        throw std::runtime_error(files[0] + ": flow_sigma '" + attrs.at("flow_sigma") +
                                 "' is not a number");
    }
  }
  flow::TrajectoryFlow f;
  if (compute) {
    flow::FlowPipeline p(s);
    f = p.run(tr);
    std::printf("computed flow: %s\n", s.describe().c_str());
  } else {
    f.obs_of = tr.obs_of;
    f.obs_sam = tr.obs_sam.empty() ? tr.obs_of : tr.obs_sam;
    f.mask_nums = tr.mask_nums;
    std::printf("stored flow (obs_of / obs_sam)\n");
  }
  const cv::Mat img = flow::compose_strip(flow::trajectory_rows(tr, f, t0, steps, s.sigma), zoom);
  flow::write_png(img, out);
  std::printf("wrote %s (%dx%d): trajectory %d, steps %d..%d\n", out.c_str(), img.cols, img.rows,
              traj, t0, std::min(tr.T, t0 + steps) - 1);
  return 0;
}

// --estimator, --mask, --sigma and --scale of extract and show: `*have_mask` / `*have_sigma`
// record that the option was given (else the task's default applies), `*compute` that one of
// them asks for computed flow (show; nullptr for extract).
void add_flow_settings(CLI::App& app, flow::FlowSettings& s, bool* have_mask, bool* have_sigma,
                       bool* compute) {
  const bool show = compute != nullptr;
  app.add_option_function<std::string>(
         "--estimator",
         [&s, compute](const std::string& v) {
           s.estimator = v;
           if (compute) *compute = true;
         },
         show ? "compute the flow with this estimator (default: the stored obs_of)"
              : "the flow estimator (default dis-medium)")
      ->type_name("NAME");
  app.add_option_function<std::string>(
         "--mask",
         [&s, have_mask, compute](const std::string& v) {
           s.mask = v;
           *have_mask = true;
           if (compute) *compute = true;
         },
         "mask SPEC (default: the task's agent prompt (manifest env), else none)")
      ->type_name("SPEC");
  app.add_option_function<double>(
         "--sigma",
         [&s, have_sigma](double v) {
           s.sigma = v;
           *have_sigma = true;
         },
         "flow colour scale (default: the task's sigma (manifest env)" +
             std::string(show ? ", else the stored flow's)" : "; required without one)"))
      ->type_name("S");
  app.add_option_function<int>(
         "--scale",
         [&s, compute](int v) {
           s.scale = v;
           if (compute) *compute = true;
         },
         "compute flow at K x the stored size; 0 = auto (obs_render if stored, else the stored "
         "size); default 0")
      ->type_name("K");
}

}  // namespace

void add_flow(CLI::App& laof, Command& run) {
  CLI::App& flow = *laof.add_subcommand("flow", "optical-flow pseudo-labels");
  flow.footer(kFlowFooter);
  subcommand_group(flow, run);

  auto x = std::make_shared<ExtractOptions>();
  CLI::App& ext = *flow.add_subcommand(
      "extract",
      "write obs_of, obs_sam, mask_nums into every file of a dataset (resumable: skips finished "
      "files and parts)");
  ext.footer(kFlowFooter);
  ext.add_option("DIR|FILE", x->dir, "the dataset, or one of its files")->required();
  add_flow_settings(ext, x->job.settings, &x->have_mask, &x->have_sigma, nullptr);
  ext.add_option("--threads", x->job.threads, "chunks computed side by side (same result)")
      ->type_name("N");
  ext.add_option("--chunk", x->job.chunk, "trajectories per resumable part")->type_name("N");
  ext.add_option("--min-area", x->job.settings.min_area,
                 "colour masks: smallest component kept, pixels")
      ->type_name("N");
  ext.callback([&run, x] { run = [x] { return flow_extract(*x); }; });

  auto e = std::make_shared<EvalOptions>();
  CLI::App& ev = *flow.add_subcommand(
      "eval", "score estimators against gt_flow / gt_mask: one row per estimator and size");
  ev.footer(kFlowFooter);
  ev.add_option("DIR|FILE", e->path, "the dataset, or one of its files");
  ev.add_flag("--synthetic", e->synthetic, "synthetic trajectories instead of a dataset");
  ev.add_option("--estimators", e->names, "comma-separated, or all (default: every flow estimator)")
      ->type_name("L")
      ->delimiter(',')
      ->default_str("");
  ev.add_option("--scale", e->scale,
                "the render scale for the second row (default: obs_render, else 4)")
      ->type_name("K")
      ->default_str("");
  ev.add_option("--trajectories", e->limit, "at most N trajectories")->type_name("N");
  ev.add_option("--steps", e->steps, "at most N steps of each (0: all)")->type_name("N");
  ev.add_option("--mask", e->mask, "also score this mask against gt_mask (IoU, precision, recall)")
      ->type_name("SPEC");
  ev.callback([&run, e] { run = [e] { return flow_eval(*e); }; });

  auto s = std::make_shared<ShowOptions>();
  CLI::App& sh = *flow.add_subcommand(
      "show", "a PNG strip: frames, global flow, masked flow, gt flow, gt mask");
  sh.footer(kFlowFooter);
  sh.add_option("DIR|FILE", s->path, "the dataset, or one of its files");
  sh.add_flag("--synthetic", s->synthetic, "a synthetic trajectory instead of a dataset");
  sh.add_option("--out", s->out, "the PNG to write")->type_name("X.png")->required();
  sh.add_option("--traj", s->traj, "which trajectory (global index)")->type_name("N");
  sh.add_option("--t0", s->t0, "first step")->type_name("T");
  sh.add_option("--steps", s->steps, "steps shown")->type_name("N");
  sh.add_option("--zoom", s->zoom, "tile magnification")->type_name("Z");
  add_flow_settings(sh, s->s, &s->have_mask, &s->have_sigma, &s->compute);
  sh.callback([&run, s] { run = [s] { return flow_show(*s); }; });
}

int flow_strip(const std::string& dataset, const std::string& png) {
  ShowOptions s;
  s.path = dataset;
  s.out = png;
  return flow_show(s);
}

}  // namespace laof::cli
