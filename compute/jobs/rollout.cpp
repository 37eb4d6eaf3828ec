#include "jobs/rollout.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>

#include "data/window_reader.h"
#include "envs/env.h"
#include "nn/ops/loss.h"

namespace laof::jobs {

RolloutResult run_rollouts(BatchData& data, const TrainingSetup& s, const ActionScores& act) {
  const data::Manifest& man = data.dataset().manifest();
  if (man.env.empty())
    throw std::invalid_argument(data.dataset().dir() +
                                ": the manifest names no environment; rollouts need one");
  const envs::Knobs knobs = envs::knobs_from_map(man.knobs);
  const int E = s.decoder.episodes;
  if (E <= 0) throw std::invalid_argument("decoder.episodes must be positive");
  std::vector<std::unique_ptr<envs::Env>> env;
  for (int i = 0; i < E; ++i) {
    env.push_back(envs::make_env(man.env, knobs));
    env.back()->set_ground_truth(false);
    env.back()->reset(s.decoder.rollout_seed + static_cast<uint64_t>(i));
  }
  const envs::Env& first = *env.front();
  const int S = first.obs_size();
  if (S != s.model.image_size)
    throw std::invalid_argument("environment " + man.env + " renders " + std::to_string(S) +
                                " px but the model takes " + std::to_string(s.model.image_size));
  const bool discrete = first.action_space().discrete;
  const int limit = s.decoder.max_episode_steps;
  RolloutResult r;
  r.episodes = E;
  for (;;) {
    std::vector<int> live;
    for (int i = 0; i < E; ++i)
      if (!env[static_cast<size_t>(i)]->done() &&
          (limit == 0 || env[static_cast<size_t>(i)]->t() < limit))
        live.push_back(i);
    if (live.empty()) break;
    const int B = static_cast<int>(live.size());
    nn::Tensor obs = nn::Tensor::empty({B, 3, S, S});
    for (int k = 0; k < B; ++k)
      data::to_nchw_float(env[static_cast<size_t>(live[static_cast<size_t>(k)])]->obs().data(), 1,
                          S, S, 3, obs.data() + static_cast<int64_t>(k) * 3 * S * S);
    std::vector<int> instr;
    const std::vector<std::string>& vocab = data.instructions();
    for (int k = 0; k < B && !vocab.empty(); ++k) {
      const std::string text =
          env[static_cast<size_t>(live[static_cast<size_t>(k)])]->instruction();
      const auto it = std::lower_bound(vocab.begin(), vocab.end(), text);
      instr.push_back(it != vocab.end() && *it == text ? static_cast<int>(it - vocab.begin()) : -1);
    }
    const nn::Tensor a = act(obs, instr);
    const std::vector<int> pick = discrete ? nn::argmax_rows(a) : std::vector<int>{};
    for (int k = 0; k < B; ++k) {
      envs::Env& e = *env[static_cast<size_t>(live[static_cast<size_t>(k)])];
      if (discrete) {
        e.step(pick[static_cast<size_t>(k)]);
      } else {
        std::vector<float> v(a.data() + static_cast<int64_t>(k) * a.dim(1),
                             a.data() + static_cast<int64_t>(k + 1) * a.dim(1));
        for (float& x : v) x = std::clamp(x, -1.f, 1.f);
        e.step(std::span<const float>(v));
      }
      ++r.steps;
    }
  }
  double sum = 0, sq = 0;
  int wins = 0;
  for (const auto& e : env) {
    sum += e->episode_return();
    sq += e->episode_return() * e->episode_return();
    wins += e->success() ? 1 : 0;
  }
  r.mean_return = sum / E;
  r.std_return = std::sqrt(std::max(0.0, sq / E - r.mean_return * r.mean_return));
  r.success_rate = static_cast<double>(wins) / E;
  r.has_levels = man.has_return_levels && man.expert_return != man.random_return;
  r.random_return = man.random_return;
  r.expert_return = man.expert_return;
  r.normalised_return =
      r.has_levels ? (r.mean_return - man.random_return) / (man.expert_return - man.random_return)
                   : std::numeric_limits<double>::quiet_NaN();
  return r;
}

RolloutResult rollout_policy(const LatentPolicy& policy, const std::vector<float>& params,
                             BatchData& data, const TrainingSetup& s) {
  return run_rollouts(data, s, [&](const nn::Tensor& obs, const std::vector<int>& instr) {
    nn::Graph g(policy.store, params.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
    return g.value(policy(g, g.constant(obs), instr));
  });
}

}  // namespace laof::jobs
