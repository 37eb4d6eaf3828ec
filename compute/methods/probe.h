#pragma once
// Latent-quality probe (paper Sec. 5, reference-facts.md): a fresh MLP D-128-128-n trained on
// frozen latents to predict the true action; accuracy for discrete actions, MSE for continuous.
//
// Honest protocol: the samples are split (by a counter-RNG permutation of `seed`) into a fit
// part and a held-out part; the probe is trained on the fit part and scored on both. The
// held-out score is the metric; the fit-part score is what the authors reported (they trained
// and scored on the same split) and is returned labelled as such. Inputs are standardised with
// the fit part's per-dimension mean and std (a latent of tiny scale otherwise starves the
// probe). Training: AdamW lr 1e-3, batch 128, `steps` steps (>= 1,300, the authors' 3 epochs
// on ~58k samples, unless told otherwise) drawn with replacement by the counter RNG.
#include <cstdint>
#include <vector>

namespace laof::methods {

struct ProbeConfig {
  int steps = 1300;
  int batch = 128;
  float lr = 1e-3f;
  float held_out_fraction = 0.5f;
  uint64_t seed = 1;
  std::vector<int> hidden = {128, 128};
};

struct ProbeResult {
  double held_out = 0.0;  // accuracy (discrete) or MSE (continuous) on the held-out part
  double fit = 0.0;       // the same on the part it was trained on (the authors' number)
  int n_fit = 0, n_held_out = 0;
  double chance = 0.0;  // discrete: share of the most frequent held-out action
};

// latents: [n, d] row-major. Discrete: labels in [0, num_actions).
ProbeResult probe_discrete(const std::vector<float>& latents, int n, int d,
                           const std::vector<int>& labels, int num_actions, const ProbeConfig& cfg);
// Continuous: targets [n, a] row-major; the score is the mean squared error per element.
ProbeResult probe_continuous(const std::vector<float>& latents, int n, int d,
                             const std::vector<float>& targets, int a, const ProbeConfig& cfg);

}  // namespace laof::methods
