// `laof demo`: the README's main job (issues 7, 19). On loopback it starts a coordinator and two
// workers, generates a small dataset of a task with moving distractors (default fish) in the
// benchmark regime (frames stored at 32 px, rendered at 64, so every action moves the agent
// visibly; the expert's epsilon 0.5 makes every action common), extracts flow on the renders
// (DIS, the task's colour mask and sigma; it says how often the mask finds the agent, and warns
// when LAOF's flow target is empty), trains the supervised ceiling, LAPO, LAOF, LAOM-Action and
// LAOF-Action (1 % labels) as distributed jobs, probes each (probe v2 over the checkpoints and
// at the end, as evaluation jobs) next to its floor (the random-init IDM) and writes a report.
// Dataset and flow jobs run on the service when the coordinator accepts them and locally otherwise
// (the output says which).
//   laof demo [--out DIR] [--task chase|fish|...] [--distractors N] [--local] [--workers N]
//             [--steps N] [--methods a,b,...] [--quick]
// Default: fish without its moving distractors (with them no latent of LAPO or LAOF leaves the
// floor within 3,000 steps, docs/RESULTS.md, which is more than 10 minutes allow), the
// supervised ceiling, LAPO and LAOF for 3,000 steps.
// The spec is deploy/jobs/<task>32.textproto, the method chosen by model.method.
// --quick shrinks every stage to a smoke run (the test of the demo), not a measurement.
#include <google/protobuf/text_format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <stdexcept>

#include "clock.h"
#include "coordinator/journal.h"
#include "data/trajectory_file.h"
#include "demo_cluster.h"
#include "envs/generate.h"
#include "envs/tasks.h"
#include "flow/job.h"
#include "io/files.h"
#include "jobs/dataset_batches.h"
#include "jobs/job_spec.h"
#include "jobs/run.h"
#include "options.h"
#include "report_plot.h"

namespace laof::cli {
namespace {

namespace fs = std::filesystem;

void say(const std::string& s) {
  std::printf("%s\n", s.c_str());
  std::fflush(stdout);
}

// Share of the test split's frames whose masked flow (obs_sam, the flow decoder's target) has
// any non-black pixel: near 0 when the colour mask never finds the agent (chase at 16 px), in
// which case LAOF's flow target is empty and any difference from LAPO is not a flow effect.
double agent_flow_share(const std::string& dir) {
  int64_t frames = 0, with_agent = 0;
  for (const std::string& f : flow::dataset_files(dir)) {
    if (fs::path(f).filename().string().rfind("test-", 0) != 0) continue;
    const data::TrajectoryFileReader r(f);
    for (const std::string& g : r.groups()) {
      const data::Trajectory t = r.read(g, data::kObsSam);
      const size_t per = static_cast<size_t>(t.H) * static_cast<size_t>(t.W) * 3;
      for (int64_t k = 0; per > 0 && k < t.T; ++k) {
        const uint8_t* p = t.obs_sam.data() + static_cast<size_t>(k) * per;
        with_agent += std::any_of(p, p + per, [](uint8_t v) { return v != 0; }) ? 1 : 0;
        ++frames;
      }
    }
  }
  return frames > 0 ? static_cast<double>(with_agent) / static_cast<double>(frames) : 0.0;
}

struct MethodRun {
  std::string key;  // spec file suffix
  std::string label;
  proto::JobSpec spec;
  proto::RunSummary summary;
  std::vector<double> probe_steps, probe_acc;
  std::string where = "local";
};

const std::map<std::string, std::string> kLabels = {
    {"supervised", "supervised IDM (ceiling)"},
    {"lapo", "LAPO"},
    {"laof", "LAOF"},
    {"laom_action", "LAOM-Action (1 %)"},
    {"laof_action", "LAOF-Action (1 %)"},
};

// The demo's budget (<= 10 minutes on 2 cores for its three jobs, docs/RESULTS.md has longer
// runs): the spec's model and data, fewer steps and an 8k-window probe fit set.
const std::vector<std::string> kDemoOverrides = {"steps=3000", "probe.fit_windows=8192"};
constexpr int64_t kCurveEvery = 1000;  // checkpoints probed for the curve

struct DemoOptions {
  std::string out = "runs/demo";
  std::string task = "fish";
  bool local = false;
  int workers = 2;
  int64_t steps = 0;
  bool quick = false;
  std::vector<std::string> methods = {"supervised", "lapo", "laof"};
  int distractor_count = 0;
};

int demo(DemoOptions opts) {
  std::string& out = opts.out;
  std::string& task = opts.task;
  bool& local = opts.local;
  int& workers = opts.workers;
  int64_t& steps = opts.steps;
  bool& quick = opts.quick;
  std::vector<std::string>& methods = opts.methods;
  int& distractor_count = opts.distractor_count;
  install_interrupt_handler();
  const auto t_start = Clock::now();
  const std::string src = LAOF_SOURCE_DIR;
  const envs::TaskInfo& info = envs::task_info(task);  // throws for an unknown task
  const std::string distractors = distractor_count == 0
                                      ? std::string("no moving distractors")
                                      : std::to_string(distractor_count) + " moving distractors";
  char sigma_text[32];
  std::snprintf(sigma_text, sizeof sigma_text, "%g", info.flow_sigma);
  const std::string data_dir = out + "/data/" + task + "32-d" + std::to_string(distractor_count),
                    report = out + "/report";
  fs::create_directories(report + "/specs");
  say("laof demo: latent actions with and without the optical-flow constraint on " + task +
      " (32 px\nrendered at 64, " + distractors + "), " +
      std::string(local ? "in this process"
                        : "on a local service: a coordinator and " + std::to_string(workers) +
                              " workers over DDS on loopback") +
      ". Output: " + out + "\n");
  std::unique_ptr<LocalCluster> cluster;
  if (!local) {
    say("[1/5] starting the coordinator and " + std::to_string(workers) + " workers (logs in " +
        out + "/cluster)");
    cluster = std::make_unique<LocalCluster>(out + "/cluster", workers, 1,
                                             src + "/deploy/dds/loopback.xml");
  }
  auto on_service = [&](const proto::JobSpec& spec, const std::string& what) -> bool {
    if (!cluster) return false;
    const std::vector<JobOutcome> r =
        run_jobs(*cluster, {spec}, std::chrono::seconds(300), [](const std::string& l) { say(l); });
    if (r[0].state == "done") return true;
    if (r[0].state == "rejected" && r[0].message.find("not supported") != std::string::npos) {
      say("  the coordinator does not run " + what + " jobs yet (" + r[0].message +
          "); running it in this process");
      return false;
    }
    throw std::runtime_error(what + " job " + r[0].state + ": " + r[0].message);
  };

  // 2. Dataset.
  const auto t_data = Clock::now();
  if (!fs::exists(data_dir + "/dataset.json")) {
    say("[2/5] dataset: " + task + ", 120 episodes, 32 px rendered at 64, expert epsilon 0.5, " +
        distractors);
    proto::JobSpec ds;
    ds.set_name("demo-dataset");
    ds.mutable_dataset()->set_env(task);
    ds.mutable_dataset()->set_episodes(120);
    ds.mutable_dataset()->set_seed(1);
    ds.mutable_dataset()->set_out_dir(data_dir);
    ds.mutable_dataset()->set_epsilon(0.5);
    ds.mutable_dataset()->set_store_render(true);
    (*ds.mutable_dataset()->mutable_knobs())["obs_size"] = "32";
    (*ds.mutable_dataset()->mutable_knobs())["render_scale"] = "2";
    (*ds.mutable_dataset()->mutable_knobs())["distractors"] = std::to_string(distractor_count);
    if (!on_service(ds, "dataset")) {
      envs::GenerateOptions g;
      g.env = task;
      g.knobs.obs_size = 32;
      g.knobs.render_scale = 2;
      g.knobs.distractors = distractor_count;
      g.store_render = true;
      g.epsilon = 0.5;
      g.episodes = 120;
      g.seed = 1;
      g.out_dir = data_dir;
      g.threads = 2;
      const envs::GenerateSummary s = envs::generate_dataset(g);
      (void)s;
    }
  } else {
    say("[2/5] dataset: reusing " + data_dir);
  }
  // 3. Flow.
  say("[3/5] flow: DIS (medium preset) on the 64 px renders, resized to 32, colour mask \"" +
      info.agent_prompt + "\", sigma " + sigma_text + " (the task's)");
  proto::JobSpec fl;
  fl.set_name("demo-flow");
  fl.mutable_flow()->set_dataset_dir(data_dir);
  fl.mutable_flow()->set_estimator("dis-medium");
  fl.mutable_flow()->set_mask(info.agent_prompt);
  fl.mutable_flow()->set_sigma(static_cast<float>(info.flow_sigma));
  if (!on_service(fl, "flow")) {
    flow::JobOptions f;
    f.settings.estimator = "dis-medium";
    f.settings.mask = info.agent_prompt;
    f.settings.sigma = info.flow_sigma;
    f.threads = 2;
    const flow::JobReport r = flow::run_flow_job(data_dir, f);
    if (!r.failed.empty()) throw std::runtime_error(r.failed[0].first + ": " + r.failed[0].second);
  }
  const double data_seconds = since(t_data);
  const double agent_share = agent_flow_share(data_dir);
  char share_text[160];
  std::snprintf(share_text, sizeof share_text,
                "the colour mask finds the agent in %.0f %% of the test frames", 100 * agent_share);
  say("  flow target: " + std::string(share_text));
  flow_strip(data_dir, report + "/flow-strip.png");

  // 4. Stage 1.
  std::vector<MethodRun> runs;
  for (const std::string& m : methods) {
    MethodRun r;
    r.key = m;
    r.label = kLabels.count(m) ? kLabels.at(m) : m;
    const std::string file = src + "/deploy/jobs/" + task + "32.textproto";
    r.spec = jobs::parse_spec(io::read_file(file), file);
    std::vector<std::string> ov = {"data.dataset_dir=" + fs::absolute(data_dir).string(),
                                   "name=demo-" + m, "model.method=" + m};
    if (m == "supervised") ov.push_back("action_ratio=1");
    for (const std::string& o : kDemoOverrides) ov.push_back(o);
    if (steps > 0) ov.push_back("steps=" + std::to_string(steps));
    if (quick)  // a smoke run of every part (tests/CMakeLists.txt), not a measurement
      for (const char* q : {"steps=30", "probe.steps=100", "probe.samples=256",
                            "probe.fit_windows=256", "distill.steps=10", "decoder.steps=10",
                            "decoder.episodes=2", "decoder.max_episode_steps=20"})
        ov.push_back(q);
    jobs::apply_overrides(r.spec, ov);
    std::ofstream(report + "/specs/" + task + "32-" + m + ".textproto") << jobs::spec_text(r.spec);
    runs.push_back(r);
  }
  say("[4/5] stage 1 of " + std::to_string(runs.size()) + " methods" +
      (cluster ? " as distributed jobs" : " in this process"));
  const auto t1 = Clock::now();
  std::vector<std::string> ckpt_dirs(runs.size());
  std::vector<std::string> finals(runs.size());
  if (cluster) {
    std::vector<proto::JobSpec> specs;
    for (const MethodRun& r : runs) {
      proto::JobSpec s = r.spec;
      jobs::apply_overrides(s,
                            {"distill.steps=0", "checkpoint_every=" + std::to_string(kCurveEvery)});
      specs.push_back(s);
    }
    const std::vector<JobOutcome> res =
        run_jobs(*cluster, specs, std::chrono::seconds(900), [](const std::string& l) { say(l); });
    for (size_t i = 0; i < res.size(); ++i) {
      if (res[i].state != "done")
        throw std::runtime_error(runs[i].key + ": job " + res[i].state + ": " + res[i].message);
      finals[i] = res[i].result.checkpoint;
      ckpt_dirs[i] = fs::path(finals[i]).parent_path().string();
      runs[i].where = "service (" + std::to_string(workers) + " workers)";
    }
  }
  const double stage1_seconds = since(t1);

  // 5. Evaluation: probes over the checkpoints, stages 2 and 3.
  say(std::string("[5/5] evaluation: held-out probe (and stages 2-3 where the spec has them)") +
      (cluster ? " as evaluation jobs (one worker each)" : " in this process"));
  if (cluster) {
    // The probe curve of each distributed run, from its checkpoints (in this process).
    for (size_t i = 0; i < runs.size(); ++i) {
      MethodRun& r = runs[i];
      jobs::TrainingRun tr(jobs::training_setup(r.spec), 2);
      for (int64_t s = kCurveEvery; s < tr.setup.steps; s += kCurveEvery) {
        const std::string ck = ckpt_dirs[i] + "/ckpt-" + std::to_string(s) + ".safetensors";
        if (!fs::exists(ck)) continue;
        tr.load_parameters(ck);
        const proto::ProbePoint p = jobs::probe_latent(tr, s);
        r.probe_steps.push_back(static_cast<double>(s));
        r.probe_acc.push_back(p.held_out());
      }
    }
    // The final probe and stages 2-3 on the workers.
    std::vector<proto::JobSpec> evals;
    for (size_t i = 0; i < runs.size(); ++i) {
      proto::JobSpec e;
      e.set_name("demo-eval-" + runs[i].key);
      *e.mutable_evaluation()->mutable_training() = runs[i].spec.training();
      e.mutable_evaluation()->set_checkpoint(finals[i]);
      e.mutable_evaluation()->set_out_dir(out + "/runs/" + runs[i].key);
      evals.push_back(e);
    }
    const std::vector<JobOutcome> res =
        run_jobs(*cluster, evals, std::chrono::seconds(900), [](const std::string& l) { say(l); });
    for (size_t i = 0; i < res.size(); ++i) {
      if (res[i].state != "done")
        throw std::runtime_error(runs[i].key + ": evaluation " + res[i].state + ": " +
                                 res[i].message);
      const std::string path = res[i].result.checkpoint + "/summary.textproto";
      if (!google::protobuf::TextFormat::ParseFromString(io::read_file(path), &runs[i].summary))
        throw std::runtime_error(path + ": not a RunSummary");
    }
  } else {
    for (MethodRun& r : runs) {
      jobs::RunOptions o;
      o.out_dir = out + "/runs/" + r.key;
      o.threads = 2;
      o.progress_every = 0;
      o.progress = [&](const std::string& l) {
        if (l.rfind("  probe", 0) == 0 || l.rfind("  rollouts", 0) == 0 || l.rfind("stage", 0) == 0)
          say("  " + r.key + ": " + l.substr(l.find_first_not_of(' ')));
      };
      r.summary = jobs::run_training_job(r.spec, o);
    }
  }
  for (MethodRun& r : runs) {
    // The floor (the random-init IDM) starts each curve; local runs probe at the spec's
    // probe.every themselves; distributed ones add the final probe.
    if (r.summary.has_floor()) {
      r.probe_steps.insert(r.probe_steps.begin(), 0.0);
      r.probe_acc.insert(r.probe_acc.begin(), r.summary.floor().held_out());
    }
    for (const proto::ProbePoint& p : r.summary.probe()) {
      r.probe_steps.push_back(static_cast<double>(p.step()));
      r.probe_acc.push_back(p.held_out());
    }
    char line[256];
    std::snprintf(line, sizeof line, "  %-18s probe held-out %.3f (floor %.3f)", r.key.c_str(),
                  r.summary.probe(r.summary.probe_size() - 1).held_out(),
                  r.summary.floor().held_out());
    say(line);
  }
  // Report.
  auto ret_text = [](const proto::RunSummary& s) {
    if (!s.has_rollout()) return std::string("-");
    char b[64];
    std::snprintf(b, sizeof b, "%.3f +- %.3f (%d episodes)", s.rollout().normalised_return(),
                  s.rollout().normalised_return_se(), s.rollout().episodes());
    return std::string(b);
  };
  std::string table =
      "| method | probe held-out acc. | floor (random-init IDM) | authors' protocol | chance | "
      "distinct latents | normalised return +- SE | stage 1 ran on |\n"
      "|---|---|---|---|---|---|---|---|\n";
  double best_laof = NAN, floor_sum = 0.0, ceiling = NAN;
  std::string best_laof_label;
  for (const MethodRun& r : runs) {
    const proto::ProbePoint& p = r.summary.probe(r.summary.probe_size() - 1);
    floor_sum += r.summary.floor().held_out();
    if (r.key == "supervised") ceiling = p.held_out();
    char row[512];
    std::snprintf(row, sizeof row, "| %s | %.3f | %.3f | %.3f | %.3f | %s | %s | %s |\n",
                  r.label.c_str(), p.held_out(), r.summary.floor().held_out(), p.authors(),
                  p.chance(),
                  r.key == "supervised" ? "-" : std::to_string(p.distinct_latents()).c_str(),
                  ret_text(r.summary).c_str(), r.where.c_str());
    table += row;
    if (r.key.rfind("laof", 0) == 0 && r.key.find("action") == std::string::npos &&
        !(p.held_out() <= best_laof)) {
      best_laof = p.held_out();
      best_laof_label = r.label;
    }
  }
  const double floor = floor_sum / static_cast<double>(runs.size());
  const double headroom = ceiling - floor;
  char head_text[256];
  if (std::isnan(ceiling))
    std::snprintf(head_text, sizeof head_text,
                  "Floor (random-init IDM, mean over the jobs) %.3f; no ceiling (run "
                  "--methods with supervised).",
                  floor);
  else
    std::snprintf(head_text, sizeof head_text,
                  "Floor (random-init IDM, mean over the jobs) %.3f, ceiling (supervised IDM) "
                  "%.3f: headroom %.3f%s.",
                  floor, ceiling, headroom,
                  headroom < 0.15 ? " -- NO HEADROOM: the methods cannot be compared here" : "");
  std::vector<Series> probe_series, wm_series, fm_series;
  for (const MethodRun& r : runs) {
    probe_series.push_back({r.label, r.probe_steps, r.probe_acc});
    // Stage-1 losses: the coordinator's job log for distributed runs, the run's own otherwise.
    const std::string jl =
        (cluster ? ckpt_dirs[&r - runs.data()] : out + "/runs/" + r.key) + "/metrics.jsonl";
    wm_series.push_back(read_metric(jl, "wm_loss", r.label, 25));
    if (r.key.find("laof") != std::string::npos)
      fm_series.push_back(read_metric(jl, "fm_loss", r.label, 25));
  }
  PlotOptions po;
  po.title = "held-out probe accuracy (" + task + " 32 px, " + distractors + ")";
  po.xlabel = "stage-1 step";
  po.ylabel = "accuracy";
  po.has_reference = true;
  po.reference = runs[0].summary.probe(runs[0].summary.probe_size() - 1).chance();
  po.reference_label = "chance";
  line_plot(report + "/probe.png", probe_series, po);
  if (!wm_series.empty()) {
    PlotOptions lo;
    lo.title = "FDM loss (wm_loss)";
    lo.xlabel = "stage-1 step";
    lo.ylabel = "pixel MSE";
    lo.log_y = true;
    line_plot(report + "/wm_loss.png", wm_series, lo);
    lo.title = "flow loss (fm_loss)";
    line_plot(report + "/fm_loss.png", fm_series, lo);
  }
  const double wall = since(t_start);
  // The verdict: a difference below 0.02 is called level (the seed-to-seed spread of one
  // method is +-0.02-0.07, docs/RESULTS.md).
  auto compare = [floor](const std::string& a, double x, const std::string& b, double y) {
    char buf[256];
    const char* rel = x > y + 0.02 ? "ahead of" : x < y - 0.02 ? "behind" : "level with";
    std::snprintf(buf, sizeof buf, "%s is %s %s: %.3f vs %.3f held-out probe accuracy%s.",
                  a.c_str(), rel, b.c_str(), x, y,
                  std::max(x, y) < floor + 0.05 ? " (both within 0.05 of the floor: neither "
                                                  "latent encodes the action)"
                                                : "");
    return std::string(buf);
  };
  std::string verdict = std::string(head_text) + "\n";
  std::map<std::string, double> acc;
  for (const MethodRun& r : runs)
    acc[r.key] = r.summary.probe(r.summary.probe_size() - 1).held_out();
  if (!std::isnan(ceiling) && headroom < 0.15) {
    // No comparison without headroom (issue 19): the data, not the methods, would be measured.
  } else if (acc.count("lapo") && !std::isnan(best_laof))
    verdict += compare(best_laof_label, best_laof, "LAPO", acc["lapo"]) + "\n";
  if ((std::isnan(ceiling) || headroom >= 0.15) && acc.count("laom_action") &&
      acc.count("laof_action"))
    verdict += compare("LAOF-Action", acc["laof_action"], "LAOM-Action", acc["laom_action"]) + "\n";
  verdict += "One seed and " + std::to_string(runs[0].spec.training().steps()) +
             " steps: differences under ~0.05 are within the seed-to-seed spread; "
             "docs/RESULTS.md has the longer runs and more seeds.";
  if (agent_share < 0.05)
    verdict += std::string("\nCaution: ") + share_text +
               ", so the flow decoder's target is (almost) empty: a difference between LAOF and "
               "LAPO here is not an optical-flow effect (docs/RESULTS.md, chase).";
  std::ofstream md(report + "/report.md");
  md << "# laof demo report\n\n"
     << task << " at 32 px (rendered at 64) with " << distractors
     << "; 120 episodes, expert epsilon 0.5; flow: DIS medium on the renders, colour mask \""
     << info.agent_prompt << "\", sigma " << sigma_text << ". Stage 1 "
     << (cluster ? "ran as distributed jobs on " + std::to_string(workers) + " workers"
                 : "ran in this process")
     << (cluster ? "; the final probe, the latent policy (stage 2), the action decoder and "
                   "rollouts (stage 3) ran as evaluation jobs on the workers; the earlier probes "
                   "(from the checkpoints) in this process.\n\n"
                 : "; everything else too.\n\n")
     << table << "\n"
     << verdict << "\n\n"
     << "Wall time " << static_cast<int>(wall) << " s (data and flow "
     << static_cast<int>(data_seconds) << " s, stage 1 " << static_cast<int>(stage1_seconds)
     << " s).\n\n"
     << "The probe (v2) is a fresh MLP fitted on the latents of training windows outside the "
        "labelled subset and scored on every test window (held-out); the floor is the same probe "
        "of the job's IDM at its random initialisation, the ceiling the IDM trained on every true "
        "action. The authors' protocol fits and scores on the same test windows (not held out). "
        "Distinct latents: the quantised latents the FDM sees over the test windows (1 = "
        "collapsed codebook). One seed only: see docs/RESULTS.md.\n\n"
     << "![probe](probe.png)\n\n"
     << (wm_series.empty() ? "" : "![wm loss](wm_loss.png) ![fm loss](fm_loss.png)\n\n")
     << "![flow strip](flow-strip.png)\n\n"
     << "Job specs: specs/. Runs (metrics.jsonl, TensorBoard events, checkpoints, summaries): "
        "../runs/.\n";
  md.close();
  say("\n" + table);
  if (!verdict.empty()) say(verdict);
  char tail[256];
  std::snprintf(tail, sizeof tail, "wall time %.0f s; report: %s/report.md", wall, report.c_str());
  say(tail);
  return 0;
}

}  // namespace

void add_demo(CLI::App& laof, Command& run) {
  auto o = std::make_shared<DemoOptions>();
  CLI::App& d = *laof.add_subcommand(
      "demo",
      "the README's main job: dataset, flow, and LAPO vs LAOF next to the supervised ceiling "
      "on a local service");
  d.add_option("--out", o->out, "output directory")->type_name("DIR");
  d.add_option("--task", o->task, "the task (its spec is deploy/jobs/<task>32.textproto)")
      ->check(known_task());
  d.add_option("--distractors", o->distractor_count, "moving distractors")
      ->type_name("N")
      ->check(CLI::Range(0, 32));
  d.add_flag("--local", o->local, "run every job in this process (no service)");
  d.add_option("--workers", o->workers, "workers of the local service")
      ->type_name("N")
      ->check(CLI::Range(1, 16));
  d.add_option("--steps", o->steps, "stage-1 steps (default: the demo's 3000)")
      ->type_name("N")
      ->check(at_least(1))
      ->default_str("");
  d.add_option("--methods", o->methods, "comma-separated methods")->delimiter(',');
  d.add_flag("--quick", o->quick, "shrink every stage to a smoke run (the demo's test)");
  d.callback([&run, o] { run = [o] { return demo(*o); }; });
}

}  // namespace laof::cli
