#pragma once
// Latent-quality probe (paper Sec. 5, reference-facts.md): a fresh MLP D-128-128-n trained on
// frozen latents to predict the true action; accuracy for discrete actions, MSE for continuous.
//
// Protocol (probe v2): the probe is fitted on one set of windows and scored on another set
// that the caller guarantees is disjoint from it (jobs/run.cpp: fit on windows of training
// trajectories outside the labelled subset, score on every window of the test split, so no
// window, and no trajectory, is on both sides). The authors' protocol (fit and score on the
// same test windows) is the special case fit == score and is reported as such, never as a
// held-out figure.
//
// Training: inputs standardised with the fit set's per-dimension mean and std (a latent of
// tiny scale otherwise starves the probe); AdamW lr 1e-3, batch 128, in epochs: each epoch is
// a permutation of the fit set (counter RNG keyed by (seed, epoch)) cut into consecutive
// batches, so every fit window is seen once per epoch; it runs
//   steps = max(min_steps, ceil(epochs * n_fit / batch))
// steps (the authors: 3 epochs; min_steps keeps a small fit set from being under-trained).
#include <cstdint>
#include <vector>

namespace laof::methods {

struct ProbeConfig {
  int epochs = 3;
  int min_steps = 1500;
  int batch = 128;
  float lr = 1e-3f;
  uint64_t seed = 1;
  std::vector<int> hidden = {128, 128};
  // The optimiser steps this configuration runs on a fit set of n windows.
  int64_t steps_for(int64_t n_fit) const;
};

struct ProbeResult {
  double score = 0.0;  // accuracy (discrete) or MSE (continuous) on the scored set
  double fit = 0.0;    // the same on the fit set
  int n_fit = 0, n_score = 0;
  int64_t steps = 0;    // optimiser steps run
  double chance = 0.0;  // discrete: share of the most frequent action in the scored set
};

// A set of windows: latents [n, d] row-major with discrete labels in [0, num_actions) or
// continuous targets [n, a] row-major (one of the two).
struct ProbeSet {
  std::vector<float> latents;
  std::vector<int> labels;
  std::vector<float> targets;
  int n = 0;
};

ProbeResult probe_discrete(const ProbeSet& fit, const ProbeSet& score, int d, int num_actions,
                           const ProbeConfig& cfg);
// The score is the mean squared error per element.
ProbeResult probe_continuous(const ProbeSet& fit, const ProbeSet& score, int d, int a,
                             const ProbeConfig& cfg);

}  // namespace laof::methods
