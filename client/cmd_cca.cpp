// `laof cca DIR [--split S] [--samples N] [--seed K] [--pca D]`: the paper's appendix table.
// Canonical correlations between representations of the transition o_t -> o_t+1 and the true
// action a_t on N windows of a split: the global flow RGB (obs_of), the object-centric one
// (obs_sam), the frame difference o_t+1 - o_t, and Gaussian noise of the same size as the
// control (its correlations are the finite-sample bias). Each representation is reduced to
// its top D principal components first (methods/cca.h).
#include <algorithm>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "data/action_count.h"
#include "data/dataset.h"
#include "data/window_reader.h"
#include "envs/tasks.h"
#include "methods/cca.h"
#include "options.h"

namespace laof::cli {

namespace {

struct CcaOptions {
  std::string dir, split = "test";
  int samples = 2000, pca = 50;
  uint64_t seed = 1;
};

int cca(const CcaOptions& opts) {
  const std::string& dir = opts.dir;
  const std::string& split = opts.split;
  const int samples = opts.samples, pca = opts.pca;
  const uint64_t seed = opts.seed;
  const data::Dataset ds = data::Dataset::open(dir);
  std::printf("CCA vs true actions on %d windows of %s (split '%s'), PCA to %d dims\n", samples,
              dir.c_str(), split.c_str(), pca);
  std::printf("%-22s %10s %10s\n", "representation", "first", "mean");
  for (const std::string rep : {"obs_of", "obs_sam", "frame difference", "gaussian noise"}) {
    data::WindowOptions o;
    o.split = split;
    o.seed = seed;
    o.flow_field = rep.rfind("obs_", 0) == 0 ? rep : "";
    o.require_flow = !o.flow_field.empty();
    data::WindowReader r(ds, o);
    if (r.action_dim() != 0) throw std::invalid_argument("laof cca: discrete actions only");
    // The action count as training takes it (data/action_count.h): 15 for the authors' files.
    int64_t max_label = -1;
    for (size_t i = 0; i < r.trajectories().size(); ++i)
      for (int64_t a : r.labels_of(i)) max_label = std::max(max_label, a);
    const data::ActionCount count = data::resolve_action_count(
        0, ds.manifest(), envs::task_discrete_actions(ds.manifest().env), max_label);
    for (size_t i = 0; i < r.trajectories().size(); ++i)
      data::check_labels(r.labels_of(i), count, ds.path_of(r.trajectories()[i]),
                         r.trajectories()[i].group);
    const int num_actions = count.count;
    const data::WindowBatch b = r.batch(0, 0, samples);
    const int p = b.H * b.W * 3;
    std::vector<float> x(static_cast<size_t>(samples) * p);
    for (size_t i = 0; i < x.size(); ++i)
      x[i] = rep == "frame difference"
                 ? (static_cast<float>(b.obs1[i]) - static_cast<float>(b.obs0[i])) / 255.f
                 : static_cast<float>(b.flow.empty() ? 0 : b.flow[i]) / 255.f;
    if (rep == "gaussian noise") x = methods::gaussian_noise(samples, p, seed + 17);
    std::vector<int> labels(b.ta.begin(), b.ta.end());
    const methods::CcaResult c =
        methods::cca(x, samples, p, methods::one_hot(labels, num_actions), num_actions, pca);
    std::printf("%-22s %10.3f %10.3f\n", rep.c_str(), c.first(), c.mean());
  }
  return 0;
}

}  // namespace

void add_cca(CLI::App& laof, Command& run) {
  auto o = std::make_shared<CcaOptions>();
  CLI::App& c = *laof.add_subcommand(
      "cca", "canonical correlations of flow representations with the true actions");
  c.add_option("DIR", o->dir, "the dataset")->required();
  c.add_option("--split", o->split, "the split whose windows are used")->type_name("S");
  c.add_option("--samples", o->samples, "windows")->type_name("N")->check(at_least(10));
  c.add_option("--seed", o->seed, "window sampling seed")->type_name("K")->check(at_least(0));
  c.add_option("--pca", o->pca, "principal components each representation is reduced to")
      ->type_name("D")
      ->check(at_least(1));
  c.callback([&run, o] { run = [o] { return cca(*o); }; });
}

}  // namespace laof::cli
