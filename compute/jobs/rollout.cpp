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
#include "nn/parallel.h"

namespace laof::jobs {

MeanSe mean_and_se(const std::vector<double>& x) {
  if (x.empty()) throw std::invalid_argument("mean_and_se: no values");
  const double n = static_cast<double>(x.size());
  double sum = 0.0;
  for (double v : x) sum += v;
  MeanSe r;
  r.mean = sum / n;
  if (x.size() < 2) {
    r.se = std::numeric_limits<double>::quiet_NaN();
    return r;
  }
  double sq = 0.0;
  for (double v : x) sq += (v - r.mean) * (v - r.mean);
  r.se = std::sqrt(sq / (n - 1.0)) / std::sqrt(n);
  return r;
}

int rollout_groups(const TrainingSetup& s) {
  const int E = s.decoder.episodes;
  if (E <= 0) throw std::invalid_argument("decoder.episodes must be positive");
  return (E + kRolloutGroup - 1) / kRolloutGroup;
}

int rollout_group_size(const TrainingSetup& s, int group) {
  const int groups = rollout_groups(s);
  if (group < 0 || group >= groups)
    throw std::invalid_argument("rollout group " + std::to_string(group) + " outside [0, " +
                                std::to_string(groups) + ")");
  return std::min(kRolloutGroup, s.decoder.episodes - group * kRolloutGroup);
}

RolloutGroupResult rollout_group(BatchData& data, const TrainingSetup& s, const ActionScores& act,
                                 int group) {
  const int count = rollout_group_size(s, group);
  const int first = group * kRolloutGroup;
  const data::Manifest& man = data.dataset().manifest();
  if (man.env.empty())
    throw std::invalid_argument(data.dataset().dir() +
                                ": the manifest names no environment; rollouts need one");
  const envs::Knobs knobs = envs::knobs_from_map(man.knobs);
  std::vector<std::unique_ptr<envs::Env>> env;
  for (int i = 0; i < count; ++i) {
    env.push_back(envs::make_env(man.env, knobs));
    env.back()->set_ground_truth(false);
    env.back()->reset(s.decoder.rollout_seed + static_cast<uint64_t>(first + i));
  }
  if (env.empty() || !env.front()) throw std::logic_error("rollout group without episodes");
  const envs::Env& head = *env.front();
  const int S = head.obs_size();
  if (S != s.model.image_size)
    throw std::invalid_argument("environment " + man.env + " renders " + std::to_string(S) +
                                " px but the model takes " + std::to_string(s.model.image_size));
  const bool discrete = head.action_space().discrete;
  const int limit = s.decoder.max_episode_steps;
  int64_t steps = 0;
  for (;;) {
    std::vector<int> live;
    for (int i = 0; i < count; ++i)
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
      ++steps;
    }
  }
  RolloutGroupResult r;
  r.steps = steps;
  for (int i = 0; i < count; ++i) {
    r.returns.push_back(env[static_cast<size_t>(i)]->episode_return());
    r.successes.push_back(env[static_cast<size_t>(i)]->success() ? 1 : 0);
  }
  return r;
}

RolloutResult run_rollouts(BatchData& data, const TrainingSetup& s, const ActionScores& act,
                           int threads) {
  std::vector<RolloutGroupResult> groups(static_cast<size_t>(rollout_groups(s)));
  nn::parallel_for(static_cast<int>(groups.size()), std::max(1, threads),
                   [&](int g) { groups[static_cast<size_t>(g)] = rollout_group(data, s, act, g); });
  return summarise_rollouts(data.dataset().manifest(), groups);
}

RolloutResult summarise_rollouts(const data::Manifest& man,
                                 const std::vector<RolloutGroupResult>& groups) {
  RolloutResult r;
  for (const RolloutGroupResult& g : groups) {
    if (g.returns.size() != g.successes.size())
      throw std::invalid_argument("a rollout group with " + std::to_string(g.returns.size()) +
                                  " returns and " + std::to_string(g.successes.size()) +
                                  " success flags");
    r.returns.insert(r.returns.end(), g.returns.begin(), g.returns.end());
    r.successes.insert(r.successes.end(), g.successes.begin(), g.successes.end());
    r.steps += g.steps;
  }
  const int E = static_cast<int>(r.returns.size());
  if (E == 0) throw std::invalid_argument("no rollout episodes to summarise");
  r.episodes = E;
  double sum = 0, sq = 0;
  std::vector<double> wins;
  for (int i = 0; i < E; ++i) {
    const double ret = r.returns[static_cast<size_t>(i)];
    sum += ret;
    sq += ret * ret;
    wins.push_back(r.successes[static_cast<size_t>(i)]);
  }
  r.mean_return = sum / E;
  r.std_return = std::sqrt(std::max(0.0, sq / E - r.mean_return * r.mean_return));
  r.mean_return_se = mean_and_se(r.returns).se;
  const MeanSe success = mean_and_se(wins);
  r.success_rate = success.mean;
  r.success_rate_se = success.se;
  r.has_levels = man.has_return_levels && man.expert_return != man.random_return;
  r.random_return = man.random_return;
  r.expert_return = man.expert_return;
  const double span = man.expert_return - man.random_return;
  r.normalised_return = r.has_levels ? (r.mean_return - man.random_return) / span
                                     : std::numeric_limits<double>::quiet_NaN();
  r.normalised_return_se =
      r.has_levels ? r.mean_return_se / std::abs(span) : std::numeric_limits<double>::quiet_NaN();
  return r;
}

proto::RolloutSummary rollout_summary(const RolloutResult& r) {
  proto::RolloutSummary ro;
  ro.set_episodes(r.episodes);
  ro.set_mean_return(r.mean_return);
  ro.set_std_return(r.std_return);
  ro.set_normalised_return(r.normalised_return);
  ro.set_success_rate(r.success_rate);
  ro.set_random_return(r.random_return);
  ro.set_expert_return(r.expert_return);
  ro.set_mean_return_se(r.mean_return_se);
  ro.set_normalised_return_se(r.normalised_return_se);
  ro.set_success_rate_se(r.success_rate_se);
  ro.set_group_size(kRolloutGroup);
  return ro;
}

RolloutResult rollout_policy(const LatentPolicy& policy, const std::vector<float>& params,
                             BatchData& data, const TrainingSetup& s, int threads) {
  return run_rollouts(
      data, s,
      [&](const nn::Tensor& obs, const std::vector<int>& instr) {
        nn::Graph g(policy.store, params.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
        return g.value(policy(g, g.constant(obs), instr));
      },
      threads);
}

}  // namespace laof::jobs
