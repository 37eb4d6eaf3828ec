// `laof flow extract|eval|show`: optical-flow pseudo-labels (compute/flow, issue 4).
//
//   laof flow extract DIR|FILE --estimator NAME --mask SPEC --sigma S [--scale K] [--threads N]
//   laof flow eval DIR|FILE [--estimators a,b|all] [--scale K] [--trajectories N] [--steps N]
//   laof flow show DIR|FILE|--synthetic --out X.png [--traj N] [--t0 T] [--steps N] ...
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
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

namespace laof::cli {
namespace {

void usage() {
  std::printf(
      "usage: laof flow extract DIR|FILE [--estimator NAME] [--mask SPEC] [--sigma S] [options]\n"
      "       laof flow eval DIR|FILE [--estimators a,b,...|all] [options]\n"
      "       laof flow show DIR|FILE|--synthetic --out X.png [options]\n"
      "estimators: dis-ultrafast dis-fast dis-medium farneback tvl1 oracle diff\n"
      "mask SPEC:  none | gt | a colour prompt (\"green\", \"purple\", \"orange-white\", ...)\n"
      "extract (writes obs_of, obs_sam, mask_nums into every file; resumable, skips finished):\n"
      "  --estimator NAME  default dis-medium\n"
      "  --mask SPEC       default: the task's agent prompt (manifest env), else none\n"
      "  --sigma S         default: the task's sigma (manifest env), else required\n"
      "  --scale K         compute flow at K x the stored size; 0 = auto (obs_render if stored,\n"
      "                    else the stored size); default 0\n"
      "  --threads N       chunks computed side by side (same result; default 1)\n"
      "  --chunk N         trajectories per resumable part (default 16)\n"
      "  --min-area N      colour masks: smallest component kept, pixels (default 3)\n"
      "eval (against gt_flow / gt_mask; one row per estimator and compute size):\n"
      "  --estimators L    comma-separated, or all (default: every flow estimator)\n"
      "  --scale K         the render scale for the second row (default: obs_render, else 4)\n"
      "  --trajectories N  at most N trajectories (default 8); --steps N at most N steps each\n"
      "  --mask SPEC       also score this mask against gt_mask (IoU, precision, recall)\n"
      "show (a PNG strip: frames, global flow, masked flow, gt flow, gt mask):\n"
      "  --traj N --t0 T --steps N   which trajectory (global index) and steps (default 0 0 8)\n"
      "  --estimator/--mask/--sigma/--scale   compute the flow (default: the stored obs_of)\n"
      "  --zoom Z          tile magnification (default 3)\n");
}

std::string need_value(const Args& a, size_t& i) {
  if (i + 1 >= a.size()) throw std::invalid_argument("laof flow: " + a[i] + " needs a value");
  return a[++i];
}

double to_double(const std::string& opt, const std::string& v) {
  size_t used = 0;
  double x = 0;
  try {
    x = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != v.size())
    throw std::invalid_argument(opt + ": '" + v + "' is not a number");
  return x;
}

int to_int(const std::string& opt, const std::string& v) {
  size_t used = 0;
  int x = 0;
  try {
    x = std::stoi(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != v.size())
    throw std::invalid_argument(opt + ": '" + v + "' is not an integer");
  return x;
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

int flow_extract(const Args& a) {
  if (a.empty() || a[0].rfind("--", 0) == 0)
    throw std::invalid_argument("laof flow extract DIR ...");
  const std::string dir = a[0];
  flow::JobOptions o;
  bool have_mask = false, have_sigma = false;
  for (size_t i = 1; i < a.size(); ++i) {
    if (a[i] == "--estimator") {
      o.settings.estimator = need_value(a, i);
    } else if (a[i] == "--mask") {
      o.settings.mask = need_value(a, i);
      have_mask = true;
    } else if (a[i] == "--sigma") {
      o.settings.sigma = to_double(a[i], need_value(a, i));
      have_sigma = true;
    } else if (a[i] == "--scale") {
      o.settings.scale = to_int(a[i], need_value(a, i));
    } else if (a[i] == "--threads") {
      o.threads = to_int(a[i], need_value(a, i));
    } else if (a[i] == "--chunk") {
      o.chunk = to_int(a[i], need_value(a, i));
    } else if (a[i] == "--min-area") {
      o.settings.min_area = to_int(a[i], need_value(a, i));
    } else {
      throw std::invalid_argument("laof flow extract: unknown option '" + a[i] + "'");
    }
  }
  task_defaults(dataset_env(dir), have_mask, o.settings.mask, have_sigma, o.settings.sigma);
  if (!have_sigma)
    throw std::invalid_argument(
        "laof flow extract: --sigma is required (no task known for this dataset)");
  o.settings.validate();
  o.log = [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); };
  std::fprintf(stderr, "laof flow extract %s: %s, %d thread(s)\n", dir.c_str(),
               o.settings.describe().c_str(), o.threads);
  flow::keep_freed_memory();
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

int flow_eval(const Args& a) {
  if (a.empty()) throw std::invalid_argument("laof flow eval DIR|FILE|--synthetic ...");
  const bool synthetic = a[0] == "--synthetic";
  std::vector<std::string> names = flow::real_estimator_names();
  int scale = -1, limit = 8, steps = 0;
  std::string mask;
  for (size_t i = 1; i < a.size(); ++i) {
    if (a[i] == "--estimators") {
      const std::string v = need_value(a, i);
      names = v == "all" ? flow::estimator_names() : split_list(v);
    } else if (a[i] == "--scale") {
      scale = to_int(a[i], need_value(a, i));
    } else if (a[i] == "--trajectories") {
      limit = to_int(a[i], need_value(a, i));
    } else if (a[i] == "--steps") {
      steps = to_int(a[i], need_value(a, i));
    } else if (a[i] == "--mask") {
      mask = need_value(a, i);
    } else {
      throw std::invalid_argument("laof flow eval: unknown option '" + a[i] + "'");
    }
  }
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
    trajs = read_trajectories(a[0], 0, limit,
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

int flow_show(const Args& a) {
  if (a.empty()) throw std::invalid_argument("laof flow show DIR|FILE|--synthetic --out X.png");
  const bool synthetic = a[0] == "--synthetic";
  std::string out;
  int traj = 0, t0 = 0, steps = 8, zoom = 3;
  flow::FlowSettings s;
  bool compute = false, have_mask = false, have_sigma = false;
  for (size_t i = 1; i < a.size(); ++i) {
    if (a[i] == "--out") {
      out = need_value(a, i);
    } else if (a[i] == "--traj") {
      traj = to_int(a[i], need_value(a, i));
    } else if (a[i] == "--t0") {
      t0 = to_int(a[i], need_value(a, i));
    } else if (a[i] == "--steps") {
      steps = to_int(a[i], need_value(a, i));
    } else if (a[i] == "--zoom") {
      zoom = to_int(a[i], need_value(a, i));
    } else if (a[i] == "--estimator") {
      s.estimator = need_value(a, i);
      compute = true;
    } else if (a[i] == "--mask") {
      s.mask = need_value(a, i);
      have_mask = compute = true;
    } else if (a[i] == "--sigma") {
      s.sigma = to_double(a[i], need_value(a, i));
      have_sigma = true;
    } else if (a[i] == "--scale") {
      s.scale = to_int(a[i], need_value(a, i));
      compute = true;
    } else {
      throw std::invalid_argument("laof flow show: unknown option '" + a[i] + "'");
    }
  }
  if (out.empty()) throw std::invalid_argument("laof flow show: --out X.png is required");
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
    auto v = read_trajectories(a[0], traj, 1, data::kAllFields);
    if (v.empty()) throw std::runtime_error(a[0] + ": no trajectory " + std::to_string(traj));
    tr = std::move(v[0]);
    task_defaults(dataset_env(a[0]), have_mask, s.mask, have_sigma, s.sigma);
    if (!compute && tr.obs_of.empty()) compute = true;
    if (!have_sigma && !compute) {
      // the sigma the stored flow was made with, for the gt-flow row
      const auto files = flow::dataset_files(a[0]);
      const auto attrs = data::TrajectoryFileReader(files[0]).attributes();
      if (attrs.count("flow_sigma")) s.sigma = to_double("flow_sigma", attrs.at("flow_sigma"));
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

}  // namespace

int cmd_flow(const Args& args) {
  if (args.empty() || args[0] == "-h" || args[0] == "--help") {
    usage();
    return args.empty() ? 2 : 0;
  }
  const Args rest(args.begin() + 1, args.end());
  if (args[0] == "extract") return flow_extract(rest);
  if (args[0] == "eval") return flow_eval(rest);
  if (args[0] == "show") return flow_show(rest);
  usage();
  throw std::invalid_argument("laof flow: unknown subcommand '" + args[0] + "'");
}

}  // namespace laof::cli
