#include "jobs/run.h"

#include <google/protobuf/text_format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "data/window_reader.h"
#include "io/atomic_file.h"
#include "io/run_log.h"
#include "io/sha256.h"
#include "jobs/action_stage.h"
#include "jobs/dataset_batches.h"
#include "jobs/latent_policy.h"
#include "jobs/rollout.h"
#include "jobs/tail_mean.h"
#include "jobs/text.h"
#include "methods/codebook_use.h"
#include "methods/probe.h"
#include "methods/synthetic.h"
#include "nn/checkpoint.h"

namespace laof::jobs {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

proto::JobSpec resolved_spec(const proto::JobSpec& spec, const TrainingSetup& s) {
  proto::JobSpec r = spec;
  proto::TrainingJob& t = *r.mutable_training();
  proto::ModelSpec& m = *t.mutable_model();
  m.set_method(methods::method_name(s.model.method));
  m.set_latent(s.model.latent == methods::Latent::kVq ? "vq" : "gaussian");
  m.set_image_size(s.model.image_size);
  m.clear_impala_channels();
  for (int c : s.model.impala_channels) m.add_impala_channels(c);
  m.set_impala_features(s.model.impala_features);
  m.set_unet_base(s.model.unet_base);
  m.set_flow_weight(s.model.flow_weight);
  m.set_flow_pool(s.model.flow_pool);
  m.set_kl_weight(s.model.kl_weight);
  m.set_vq_decay(s.model.vq.decay);
  m.set_vq_codes(s.model.vq.num_codes);
  m.set_vq_restart(s.model.vq.restart);
  if (s.model.backbone == methods::Backbone::kStTransformer) {
    // Only then: the resolved specs of the CNN runs stay what they were.
    m.set_backbone("st_transformer");
    proto::TransformerSpec& tr = *m.mutable_transformer();
    tr.set_patch(s.model.transformer.patch);
    tr.set_dim(s.model.transformer.dim);
    tr.set_heads(s.model.transformer.heads);
    tr.set_depth(s.model.transformer.depth);
    tr.set_mlp_hidden(s.model.transformer.mlp_hidden);
  }
  if (s.model.text_dim > 0) {
    m.set_language("bag_of_words");
    m.set_text_dim(s.model.text_dim);
  }
  proto::OptimSpec& o = *t.mutable_optim();
  o.set_lr(s.train.schedule.base_lr);
  o.set_warmup_steps(s.train.schedule.warmup_steps);
  o.set_warmup_start_factor(s.train.schedule.start_factor);
  o.set_end_factor(s.train.schedule.end_factor);
  o.set_clip_norm(s.train.clip_norm);
  o.set_weight_decay(s.train.adamw.weight_decay);
  t.set_steps(s.steps);
  t.set_batch_size(s.train.batch_size);
  t.set_micro_shards(s.train.micro_shards);
  t.set_sync_every(s.train.sync_every);
  if (s.train.reduce_ranges > 1) t.set_reduce_ranges(s.train.reduce_ranges);
  t.set_seed(s.train.seed);
  t.set_checkpoint_every(s.checkpoint_every);
  t.set_action_ratio(static_cast<float>(s.action_ratio));
  t.set_threads(s.train.threads);
  if (!s.data.synthetic) {
    t.mutable_data()->set_flow_field(s.data.flow_field.empty() ? "obs_sam" : s.data.flow_field);
    t.mutable_data()->set_train_split(s.data.train_split);
    t.mutable_data()->set_test_split(s.data.test_split);
  }
  proto::ProbeSpec& p = *t.mutable_probe();
  p.set_every(s.probe.every);
  p.set_steps(s.probe.cfg.min_steps);
  p.set_samples(s.probe.samples);
  p.set_epochs(s.probe.cfg.epochs);
  p.set_fit_windows(s.probe.fit_windows);
  proto::DistillSpec& d = *t.mutable_distill();
  d.set_steps(s.distill.steps);
  d.set_lr(s.distill.schedule.base_lr);
  d.set_warmup_steps(s.distill.schedule.warmup_steps);
  d.set_batch_size(s.distill.batch_size);
  proto::DecoderSpec& dec = *t.mutable_decoder();
  dec.set_steps(s.decoder.steps);
  dec.set_lr(s.decoder.lr);
  dec.set_batch_size(s.decoder.batch_size);
  dec.set_episodes(s.decoder.episodes);
  dec.set_rollout_seed(s.decoder.rollout_seed);
  dec.set_max_episode_steps(s.decoder.max_episode_steps);
  dec.set_input(s.decoder.fit_idm && s.decoder.fit_policy ? "both"
                : s.decoder.fit_policy                    ? "policy"
                                                          : "idm");
  return r;
}

namespace {
// The mean over the d columns of x [n, d] of each column's standard deviation (0 for n < 2).
double mean_column_std(const std::vector<float>& x, int n, int d) {
  if (n < 2 || d <= 0) return 0.0;
  const ColumnMoments m = column_moments(x.data(), n, d);
  double total = 0.0;
  for (double v : m.var) total += std::sqrt(v * n / (n - 1));
  return total / d;
}

// Per unit (column of [B, U] batches): does it take more than one value over all rows seen?
class ConstantUnits {
 public:
  void add(const nn::Tensor& h) {
    const int64_t u = h.dim(1);
    if (first_.empty()) {
      first_.assign(h.data(), h.data() + u);
      varies_.assign(static_cast<size_t>(u), 0);
    }
    for (int64_t i = 0; i < h.size(); ++i)
      if (h.data()[i] != first_[static_cast<size_t>(i % u)])
        varies_[static_cast<size_t>(i % u)] = 1;
  }
  int units() const { return static_cast<int>(first_.size()); }
  int constant() const { return static_cast<int>(std::count(varies_.begin(), varies_.end(), 0)); }

 private:
  std::vector<float> first_;
  std::vector<char> varies_;
};
}  // namespace

proto::ProbePoint probe_latent(TrainingRun& run, int64_t step) {
  const TrainingSetup& s = run.setup;
  const int d = s.model.latent_dim();
  const bool discrete = s.model.action_dim == 0;
  ConstantUnits features, trunk;  // over the scored windows
  auto add = [&](methods::ProbeSet& set, const methods::Batch& b, bool scored) {
    nn::Tensor lat;
    if (scored) {  // one pass for the latent and the IDM's spread
      const IdmActivations a =
          idm_activations(run.model, run.trainer.params(), run.trainer.buffers(), b);
      features.add(a.features);
      trunk.add(a.trunk);
      lat = a.latent;
    } else {
      lat = idm_latents(run.model, run.trainer.params(), run.trainer.buffers(), b);
    }
    set.latents.insert(set.latents.end(), lat.data(), lat.data() + lat.size());
    set.labels.insert(set.labels.end(), b.actions.begin(), b.actions.end());
    if (b.actions_cont.defined())
      set.targets.insert(set.targets.end(), b.actions_cont.data(),
                         b.actions_cont.data() + b.actions_cont.size());
    set.n += b.size();
  };
  methods::ProbeSet fit, score;
  int num_actions = s.model.num_actions;
  if (run.data) {
    auto read_all = [&](methods::ProbeSet& set, Pool pool, const std::vector<data::Window>& w) {
      for (size_t start = 0; start < w.size(); start += 256) {
        const auto first = w.begin() + static_cast<std::ptrdiff_t>(start);
        const auto last = w.begin() + static_cast<std::ptrdiff_t>(std::min(w.size(), start + 256));
        add(set, run.data->read(pool, std::vector<data::Window>(first, last)), &set == &score);
      }
    };
    read_all(fit, Pool::kAll, run.data->probe_fit_windows(s.probe.fit_windows, 0x666974ULL));
    read_all(score, Pool::kTest,
             run.data->distinct_windows(Pool::kTest, s.probe.samples, 0x70726f6265ULL));
  } else {
    // Synthetic data: fit and scored windows come from two different streams.
    const int n_fit = std::min(s.probe.fit_windows, 4096);
    const int n_score = s.probe.samples > 0 ? s.probe.samples : 2048;
    const methods::BatchSource fit_src =
        methods::rolling_noise(s.image_size, nn::hash_u64(s.data_seed, 0x666974ULL));
    const methods::BatchSource score_src =
        methods::rolling_noise(s.image_size, nn::hash_u64(s.data_seed, 0x70726f6265ULL));
    for (int done = 0; done < n_fit; done += 256)
      add(fit, fit_src(0, done / 256, std::min(256, n_fit - done)), false);
    for (int done = 0; done < n_score; done += 256)
      add(score, score_src(0, done / 256, std::min(256, n_score - done)), true);
    num_actions = 4;
  }
  methods::ProbeConfig authors_cfg = s.probe.cfg;
  authors_cfg.min_steps = 0;  // the authors' protocol: `epochs` epochs of the scored set
  auto run_probe = [&](const methods::ProbeSet& f, const methods::ProbeSet& sc,
                       const methods::ProbeConfig& cfg) {
    return discrete ? methods::probe_discrete(f, sc, d, num_actions, cfg)
                    : methods::probe_continuous(f, sc, d, s.model.action_dim, cfg);
  };
  const methods::ProbeResult r = run_probe(fit, score, s.probe.cfg);
  const methods::ProbeResult authors = run_probe(score, score, authors_cfg);
  proto::ProbePoint p;
  p.set_step(step);
  p.set_held_out(r.score);
  p.set_fit(r.fit);
  p.set_chance(r.chance);
  p.set_n_fit(r.n_fit);
  p.set_n_held_out(r.n_score);
  p.set_authors(authors.score);
  p.set_latent_std(mean_column_std(score.latents, score.n, d));
  p.set_constant_features(features.constant());
  p.set_constant_trunk_units(trunk.constant());
  p.set_trunk_units(trunk.units());
  if (run.model.quantised()) {
    nn::Tensor z = nn::Tensor::empty({score.n, d});
    std::copy(score.latents.begin(), score.latents.end(), z.data());
    const nn::VqConfig& vq = s.model.vq;
    const methods::CodebookUse u =
        methods::codebook_use(run.model.code_indices(run.trainer.buffers().data(), z), score.n,
                              vq.num_codebooks, vq.num_slots, vq.num_codes);
    p.set_distinct_latents(u.distinct_latents);
    p.set_codes_per_slot(u.codes_per_slot);
    p.set_min_codes_per_slot(u.min_codes_per_slot);
    p.set_dead_codes(u.dead_codes);
  }
  return p;
}

std::vector<int> stage3_inputs(const TrainingSetup& s) {
  if (methods::traits(s.model.method).behaviour_cloning) return {0};
  std::vector<int> v;
  if (s.decoder.fit_idm) v.push_back(0);
  if (s.decoder.fit_policy) v.push_back(1);
  return v;
}

std::string stage3_decoder_file(const std::string& out_dir, int input) {
  return out_dir + (input == 1 ? "/decoder-policy.safetensors" : "/decoder-idm.safetensors");
}

void record_stage3_rollout(proto::RunSummary& sum, const TrainingSetup& s, int input,
                           const proto::RolloutSummary& ro) {
  if (input == 1) {
    *sum.mutable_rollout_policy_decoder() = ro;
    if (!s.decoder.fit_idm) *sum.mutable_rollout() = ro;  // input "policy" alone
  } else {
    *sum.mutable_rollout() = ro;
  }
}

proto::RunSummary run_training_job(const proto::JobSpec& spec, const RunOptions& o) {
  if (o.out_dir.empty()) throw std::invalid_argument("run_training_job: no output directory");
  const auto t_start = Clock::now();
  const TrainingSetup setup0 = training_setup(spec);
  const int threads = o.threads > 0 ? o.threads : setup0.train.threads;
  auto say = [&](const std::string& line) {
    if (o.progress) o.progress(line);
  };
  fs::create_directories(o.out_dir);
  TrainingRun run(setup0, threads);
  const TrainingSetup& s = run.setup;
  const proto::JobSpec resolved = resolved_spec(spec, s);
  std::string text;
  google::protobuf::TextFormat::PrintToString(resolved, &text);
  io::write_file_atomic(o.out_dir + "/spec.textproto", text);
  say("resolved spec (" + o.out_dir + "/spec.textproto):\n" + text);

  proto::RunSummary sum;
  sum.set_name(spec.name());
  *sum.mutable_resolved_spec() = resolved;
  sum.set_method(methods::method_name(s.model.method));
  const bool bc = methods::traits(s.model.method).behaviour_cloning;
  sum.set_latent(bc                                               ? "none"
                 : s.model.method == methods::Method::kSupervised ? "continuous"
                 : s.model.latent == methods::Latent::kVq         ? "vq"
                                                                  : "gaussian");
  sum.set_discrete_actions(s.model.action_dim == 0);
  if (run.data) {
    sum.set_train_windows(run.data->windows(Pool::kAll));
    sum.set_labelled_trajectories(static_cast<int64_t>(run.data->labelled_trajectories().size()));
    sum.set_labelled_windows(run.data->windows(Pool::kLabelled));
    sum.set_test_windows(run.data->windows(Pool::kTest));
    say("data: " + std::to_string(sum.train_windows()) + " training windows, " +
        std::to_string(sum.labelled_windows()) + " labelled (" +
        std::to_string(sum.labelled_trajectories()) + " trajectories, action_ratio " +
        fmt("%g", s.action_ratio) + "), " + std::to_string(sum.test_windows()) + " test windows");
  }
  io::RunLog log(o.out_dir);
  const bool discrete = s.model.action_dim == 0;
  auto save = [&](int64_t step) {
    nn::TrainingState st;
    st.model = methods::method_name(s.model.method);
    st.params = run.trainer.params();
    st.buffers = run.trainer.buffers();
    st.has_optimizer = true;
    st.optimizer = run.trainer.optimizer();
    st.step = step;
    nn::save_checkpoint(o.out_dir + "/ckpt-" + std::to_string(step) + ".safetensors",
                        run.model.store(), st);
  };
  auto probe = [&](int64_t step) {
    const auto t0 = Clock::now();
    proto::ProbePoint p = probe_latent(run, step);
    if (step == 0 && run.trainer.steps_done() == 0)
      *sum.mutable_floor() = p;
    else
      *sum.add_probe() = p;
    const char* f = discrete ? "%.3f" : "%.5f";
    std::vector<std::pair<std::string, double>> scalars = {
        {discrete ? "probe/acc" : "probe/mse", p.held_out()},
        {discrete ? "probe/fit_acc" : "probe/fit_mse", p.fit()},
        {discrete ? "probe/authors_acc" : "probe/authors_mse", p.authors()},
        {"probe/chance", p.chance()},
        {"probe/latent_std", p.latent_std()},
        {"probe/constant_features", p.constant_features()},
        {"probe/constant_trunk_units", p.constant_trunk_units()}};
    if (run.model.quantised())
      for (const auto& kv : std::vector<std::pair<std::string, double>>{
               {"vq/distinct_latents", p.distinct_latents()},
               {"vq/codes_per_slot", p.codes_per_slot()},
               {"vq/min_codes_per_slot", p.min_codes_per_slot()},
               {"vq/dead_codes", p.dead_codes()}})
        scalars.push_back(kv);
    log.log(step, scalars);
    // The collapse flag: one distinct latent over every scored window, after training began.
    const bool collapsed = run.model.quantised() && step > 0 && p.distinct_latents() <= 1;
    if (collapsed && sum.codebook_collapsed_at() == 0) sum.set_codebook_collapsed_at(step);
    say("  probe at step " + std::to_string(step) + (step == 0 ? " (floor: random-init IDM)" : "") +
        ": held-out " + fmt(f, p.held_out()) + " on " + std::to_string(p.n_held_out()) +
        " test windows (fit on " + std::to_string(p.n_fit()) +
        " train windows: " + fmt(f, p.fit()) + "; authors' protocol " + fmt(f, p.authors()) +
        (discrete ? "; chance " + fmt("%.3f", p.chance()) : std::string()) + ")" +
        (run.model.quantised()
             ? "; codebook: " + std::to_string(p.distinct_latents()) + " distinct latents, " +
                   fmt("%.1f", p.codes_per_slot()) + " codes per slot, " +
                   std::to_string(p.dead_codes()) + " dead codes"
             : std::string()) +
        "; IDM: latent std " + fmt("%.3g", p.latent_std()) + ", constant units " +
        std::to_string(p.constant_features()) + "/" + std::to_string(s.model.impala_features) +
        " features, " + std::to_string(p.constant_trunk_units()) + "/" +
        std::to_string(p.trunk_units()) + " trunk" + " (" + fmt("%.1f", seconds_since(t0)) + " s)" +
        (collapsed ? "\n  WARNING: the codebook has collapsed: one quantised latent for all " +
                         std::to_string(p.n_held_out()) +
                         " scored windows (summary codebook_collapsed_at)"
                   : std::string()));
  };

  auto run_stage1 = [&] {
    say("stage 1: " + std::string(sum.method()) + " (" + sum.latent() + "), " +
        std::to_string(s.steps) + " steps of " + std::to_string(s.train.batch_size) + " in " +
        std::to_string(s.train.micro_shards) + " micro-shards on " + std::to_string(threads) +
        " threads");
    probe(0);  // the floor: the probe of the random-init IDM
    const auto t1 = Clock::now();
    double probe_seconds = 0;
    TailMean loss(s.steps), fdm(s.steps), flow(s.steps), perp(s.steps);
    int64_t first_step = 0;
    if (!o.stage1_checkpoint.empty()) {
      const int64_t step = run.load_parameters(o.stage1_checkpoint);
      run.trainer.set_steps_done(step);
      first_step = s.steps;
      say("  stage 1 parameters from " + o.stage1_checkpoint + " (step " + std::to_string(step) +
          ")");
    }
    // One exact step per iteration, or one local-SGD round (sync_every steps).
    auto crossed = [](int64_t before, int64_t after, int64_t every) {
      return every > 0 && after / every != before / every;
    };
    while (run.trainer.steps_done() < s.steps) {
      const int64_t step = run.trainer.steps_done();
      const methods::StepMetrics m = run.trainer.step();
      const int64_t done = run.trainer.steps_done();
      loss.add(done, m.loss);
      fdm.add(done, m.fdm);
      flow.add(done, m.flow);
      perp.add(done, m.perplexity);
      log.log(done, methods::log_scalars(m));
      if (o.progress_every > 0 && (crossed(step, done, o.progress_every) || done == s.steps)) {
        const double el = seconds_since(t1) - probe_seconds;
        say("  stage 1 step " + std::to_string(done) + "/" + std::to_string(s.steps) + "  loss " +
            fmt("%.4f", m.loss) + "  wm " + fmt("%.4f", m.fdm) + "  fm " + fmt("%.4f", m.flow) +
            "  vq_perp " + fmt("%.1f", m.perplexity) + "  " +
            fmt("%.1f", static_cast<double>(done - first_step) * s.train.batch_size / el) +
            " samples/s  ETA " +
            fmt("%.0f",
                el / static_cast<double>(done - first_step) * static_cast<double>(s.steps - done)) +
            " s");
      }
      if (crossed(step, done, s.checkpoint_every) && done != s.steps) save(done);
      if (crossed(step, done, s.probe.every) && done != s.steps) {
        const auto tp = Clock::now();
        probe(done);
        probe_seconds += seconds_since(tp);
      }
    }
    if (o.stage1_checkpoint.empty()) save(s.steps);
    sum.set_stage1_steps(s.steps);
    sum.set_stage1_seconds(seconds_since(t1) - probe_seconds);
    sum.set_final_loss(static_cast<float>(loss.mean()));
    sum.set_final_fdm(static_cast<float>(fdm.mean()));
    sum.set_final_flow(static_cast<float>(flow.mean()));
    sum.set_final_perplexity(static_cast<float>(perp.mean()));
    sum.set_params_sha256(io::sha256_floats(run.trainer.params()));
    probe(s.steps);
  };
  // Stage 1 (none for bc: its policy learns from true actions in stage 2).
  if (bc && !o.stage1_checkpoint.empty())
    throw std::invalid_argument("bc has no stage 1: a stage-1 checkpoint (" + o.stage1_checkpoint +
                                ") is not used by it; leave it out");
  if (bc)
    say("stage 1: none (bc: behaviour cloning, the policy trains on true actions in stage 2)");
  else
    run_stage1();

  // Stages 2 and 3.
  if (s.distill.steps > 0 && run.data) {
    const auto t2 = Clock::now();
    Distiller dist(run.model, run.trainer.params(), run.trainer.buffers(), *run.data, s, threads);
    // Not bc: the policy is scored against the latent's variance on fixed test windows.
    const bool score_test = !bc && run.data->windows(Pool::kTest) > 0;
    if (score_test)
      dist.prepare_test(Pool::kTest, Distiller::kTestCurveStream, Distiller::kTestCurveWindows);
    if (!o.policy_checkpoint.empty()) {
      nn::TrainingState st = nn::load_checkpoint(o.policy_checkpoint, dist.policy().store);
      if (st.step != s.distill.steps)
        throw std::runtime_error(o.policy_checkpoint + ": policy after " + std::to_string(st.step) +
                                 " distillation steps, the spec has " +
                                 std::to_string(s.distill.steps));
      dist.params() = std::move(st.params);
      dist.set_steps_done(st.step);
      say(std::string("stage 2: ") + (bc ? "bc" : "latent") + " policy from " +
          o.policy_checkpoint + " (" + std::to_string(st.step) + " steps)");
    } else {
      say(std::string("stage 2: ") +
          (bc ? "bc policy on the true action of o_t (" +
                    std::to_string(run.data->windows(Pool::kLabelled)) + " labelled windows), "
              : "latent policy, ") +
          std::to_string(s.distill.steps) + " steps of " + std::to_string(s.distill.batch_size));
      TailMean dl(s.distill.steps);
      // The test-MSE ratio curve (Distiller::curve_point).
      auto curve_point = [&](int64_t done) {
        if (score_test && Distiller::curve_point(done, s.distill.steps))
          log.log(s.steps + done, dist.curve_scalars());
      };
      curve_point(0);
      for (int64_t step = 0; step < s.distill.steps; ++step) {
        const DistillMetrics m = dist.step();
        dl.add(step + 1, m.loss);
        log.log(s.steps + step + 1, {{"distill/loss", m.loss}, {"distill/lr", m.lr}});
        curve_point(step + 1);
        if (o.progress_every > 0 &&
            ((step + 1) % o.progress_every == 0 || step + 1 == s.distill.steps))
          say("  stage 2 step " + std::to_string(step + 1) + "/" + std::to_string(s.distill.steps) +
              "  loss " + fmt("%.5f", m.loss));
      }
      sum.set_distill_loss(static_cast<float>(dl.mean()));
      sum.set_distill_seconds(seconds_since(t2));
      nn::TrainingState st;
      st.model = bc ? "bc_policy" : "latent_policy";
      st.params = dist.params();
      st.step = s.distill.steps;
      nn::save_checkpoint(o.out_dir + "/policy.safetensors", dist.policy().store, st);
    }
    sum.set_distill_steps(s.distill.steps);
    sum.set_policy_sha256(io::sha256_floats(dist.params()));
    if (bc && run.data->windows(Pool::kTest) > 0) {
      const Distiller::ActionScore a = dist.action_score(Pool::kTest, 16384, 0x6576616cULL);
      sum.set_bc_test_score(a.score);
      sum.set_bc_test_windows(a.windows);
      sum.set_bc_test_chance(a.chance);
      say("  bc held-out " + std::string(discrete ? "accuracy " : "MSE ") + fmt("%.3f", a.score) +
          " on " + std::to_string(a.windows) + " test windows" +
          (discrete ? " (chance " + fmt("%.3f", a.chance) + ")" : std::string()));
    } else if (score_test) {
      const DistillTestScore t = dist.test_score();
      sum.set_distill_test_mse(t.mse);
      sum.set_distill_test_variance(t.variance);
      sum.set_distill_test_mse_ratio(t.ratio);
      sum.set_distill_test_windows(t.windows);
      say("  stage 2 test MSE " + fmt("%.5f", t.mse) + " against the latent's variance " +
          fmt("%.5f", t.variance) + " on " + std::to_string(t.windows) + " test windows: ratio " +
          fmt("%.3f", t.ratio) + " (1 = the mean latent, 0 = perfect)");
    }
    if (run.data->windows(Pool::kLabelled) == 0) {
      say("stage 3 skipped: no labelled data (action_ratio 0)");
    } else {
      const auto t3 = Clock::now();
      auto report = [&](proto::RolloutSummary& ro, const RolloutResult& rr,
                        const std::string& who) {
        ro = rollout_summary(rr);
        say("  rollouts" + who + " (" + std::to_string(rr.episodes) +
            " episodes, seeds in groups of " + std::to_string(kRolloutGroup) +
            "; mean +- standard error): return " + fmt("%.2f", rr.mean_return) + " +- " +
            fmt("%.2f", rr.mean_return_se) + " (std " + fmt("%.2f", rr.std_return) +
            "), normalised " + fmt("%.3f", rr.normalised_return) + " +- " +
            fmt("%.3f", rr.normalised_return_se) + " (random " + fmt("%.2f", rr.random_return) +
            ", expert " + fmt("%.2f", rr.expert_return) + "), success " +
            fmt("%.2f", rr.success_rate) + " +- " + fmt("%.2f", rr.success_rate_se));
      };
      if (bc) {
        say("stage 3: the bc policy's own actions (no decoder); " +
            std::to_string(s.decoder.episodes) + " rollouts");
        if (!o.remote_rollouts) {
          proto::RolloutSummary ro;
          report(ro, rollout_policy(dist.policy(), dist.params(), *run.data, s, threads), "");
          record_stage3_rollout(sum, s, 0, ro);
        }
      } else {
        // One decoder per input asked for (decoder.input); the first reported is the summary's
        // rollout.
        bool first = true;
        for (const bool on_policy : {false, true}) {
          if (!(on_policy ? s.decoder.fit_policy : s.decoder.fit_idm)) continue;
          ActionStage act(run.model, run.trainer.params(), run.trainer.buffers(), *run.data, s);
          const DecoderResult dr = on_policy
                                       ? act.train_decoder_on_policy(dist.policy(), dist.params())
                                       : act.train_decoder();
          const std::string who = on_policy ? "fitted on pi(o_t)" : "fitted on the IDM's latent";
          say("stage 3: action decoder " + who + " on " + std::to_string(dr.labelled_windows) +
              " labelled windows (" + (discrete ? "accuracy " : "MSE ") +
              fmt("%.3f", dr.train_score) + " on them); " + std::to_string(s.decoder.episodes) +
              " rollouts");
          const ActionScore held_out = run.data->windows(Pool::kTest) > 0
                                           ? act.test_score(dist.policy(), dist.params(), 16384)
                                           : ActionScore{};
          if (on_policy)
            sum.set_decoder_policy_test_score(held_out.score);
          else
            sum.set_decoder_test_score(held_out.score);
          sum.set_decoder_test_windows(held_out.windows);
          sum.set_decoder_test_chance(held_out.chance);
          if (held_out.windows > 0)
            say("  composed policy on " + std::to_string(held_out.windows) + " test windows: " +
                (discrete ? "accuracy " : "MSE ") + fmt("%.3f", held_out.score) +
                (discrete ? " (chance " + fmt("%.3f", held_out.chance) + ")" : std::string()));
          if (o.remote_rollouts) {
            act.save(stage3_decoder_file(o.out_dir, on_policy ? 1 : 0));
          } else {
            proto::RolloutSummary ro;
            report(ro, act.rollout(dist.policy(), dist.params(), threads),
                   " (decoder " + who + ")");
            record_stage3_rollout(sum, s, on_policy ? 1 : 0, ro);
          }
          if (on_policy) sum.set_decoder_policy_train_score(dr.train_score);
          if (first) sum.set_decoder_train_score(dr.train_score);
          first = false;
        }
      }
      sum.set_stage3_seconds(seconds_since(t3));
    }
  }
  sum.set_wall_seconds(seconds_since(t_start));
  std::string st;
  google::protobuf::TextFormat::PrintToString(sum, &st);
  io::write_file_atomic(o.out_dir + "/summary.textproto", st);
  return sum;
}

}  // namespace laof::jobs
