#pragma once
// Stage-3 rollouts of a state -> action-scores policy in the dataset's environment.
//
//   episodes  seeds decoder.rollout_seed + i, i < decoder.episodes, in fixed groups of
//             kRolloutGroup consecutive seeds (the last may be short); a group is stepped in
//             lockstep (one batched forward per step over its live episodes) and the groups
//             are spread over the threads, so every episode's batch companions, and hence the
//             result, are the same for any thread count; an episode ends when the environment
//             says so or after decoder.max_episode_steps (0: no limit)
//   action    argmax of the scores (discrete) or clip(scores, -1, 1) (continuous)
//   result    mean +- standard error (sample std / sqrt(n)) of the return, of the normalised
//             return (R - random) / (expert - random) with the manifest's return levels (NaN
//             without them) and of the success rate (share of episodes the environment calls
//             a success: reach), summed in episode order
// Used by the decoder path (ActionStage::rollout: scores = d(pi(o_t))) and by behaviour
// cloning (rollout_policy: scores = pi(o_t), the policy's head is the action space).
#include <cstdint>
#include <functional>
#include <vector>

#include "jobs/dataset_batches.h"
#include "jobs/latent_policy.h"
#include "laof/run.pb.h"

namespace laof::jobs {

inline constexpr int kRolloutGroup = 16;

struct MeanSe {
  double mean = 0.0;
  double se = 0.0;  // sample standard deviation / sqrt(n); NaN for n < 2
};
// Throws std::invalid_argument on an empty x.
MeanSe mean_and_se(const std::vector<double>& x);

struct RolloutResult {
  int episodes = 0;
  double mean_return = 0.0, std_return = 0.0;  // std: population standard deviation
  double mean_return_se = 0.0;
  double normalised_return = 0.0, normalised_return_se = 0.0;  // NaN without return levels
  double success_rate = 0.0, success_rate_se = 0.0;
  double random_return = 0.0, expert_return = 0.0;
  bool has_levels = false;
  int64_t steps = 0;
  std::vector<double> returns;  // per episode, in seed order
  std::vector<int> successes;   // per episode: 1 if the environment called it a success
};

// obs [B,3,S,S] (pixels as in training), instruction ids [B] (empty for tasks without
// instructions) -> action scores [B, n].
using ActionScores =
    std::function<nn::Tensor(const nn::Tensor& obs, const std::vector<int>& instruction)>;

// Throws std::invalid_argument when the manifest names no environment, the episode count is
// not positive or the environment's frame size is not the model's.
// `act` is called from up to `threads` threads at once (one group each).
RolloutResult run_rollouts(BatchData& data, const TrainingSetup& s, const ActionScores& act,
                           int threads = 1);

// The same in parts (the service spreads the groups over its workers): group g of
// rollout_groups(s) holds the episodes [16 g, min(16 g + 16, E)); run_rollouts is
// summarise_rollouts of every group in order, whoever computed them.
struct RolloutGroupResult {
  std::vector<double> returns;  // per episode of the group, in seed order
  std::vector<int> successes;
  int64_t steps = 0;
};
int rollout_groups(const TrainingSetup& s);  // throws std::invalid_argument for no episodes
// Episodes in group g; throws std::invalid_argument for a group outside [0, rollout_groups).
int rollout_group_size(const TrainingSetup& s, int group);
RolloutGroupResult rollout_group(BatchData& data, const TrainingSetup& s, const ActionScores& act,
                                 int group);
RolloutResult summarise_rollouts(const data::Manifest& man,
                                 const std::vector<RolloutGroupResult>& groups);

// The result as the summaries store it (group_size kRolloutGroup).
proto::RolloutSummary rollout_summary(const RolloutResult& r);

// Rolls out a policy whose head is the action space (behaviour cloning): scores = pi(o_t).
RolloutResult rollout_policy(const LatentPolicy& policy, const std::vector<float>& params,
                             BatchData& data, const TrainingSetup& s, int threads = 1);

}  // namespace laof::jobs
