#pragma once
// Stage 3: an action decoder on the labelled subset, composed with the latent policy into a
// state -> action policy, and rollouts in the dataset's environment.
//
//   decoder  d(z) = Mlp_D-192-128-64-n(z)   (reference-facts.md; n actions or action dims)
//            trained on (z_t, a_t), z_t = the frozen IDM's continuous latent of every window
//            of the labelled subset (latent_policy.h idm_latents), inputs standardised with
//            the subset's mean and std; cross-entropy (discrete) or MSE (continuous); AdamW
//            `decoder.lr`, batches of `decoder.batch_size` drawn with the counter RNG.
//   policy   a_t = argmax d(pi(o_t))  (discrete)  or  clip(d(pi(o_t)), -1, 1)  (continuous)
//   rollouts jobs/rollout.h (run_rollouts with scores d(pi(o_t)))
// Deviations from the paper: PROCGEN's stage 3 was PPO (out of scope); LIBERO's action decoder
// reads the policy's latent, ours reads the IDM's latent at training time and the policy's at
// rollout (the policy was distilled to match it); no instruction embedding for `reach` yet.
#include <cstdint>
#include <string>
#include <vector>

#include "jobs/dataset_batches.h"
#include "jobs/latent_policy.h"
#include "jobs/rollout.h"
#include "nn/blocks/mlp.h"

namespace laof::jobs {

struct DecoderResult {
  double train_score = 0.0;  // accuracy (discrete) or MSE on the labelled subset
  int64_t labelled_windows = 0;
};

class ActionStage {
 public:
  ActionStage(const methods::LatentActionModel& model, const std::vector<float>& idm_params,
              const std::vector<float>& idm_buffers, BatchData& data, const TrainingSetup& s);
  DecoderResult train_decoder();
  // Rolls out argmax d(pi(o_t)) with the stage-2 policy parameters.
  RolloutResult rollout(const LatentPolicy& policy, const std::vector<float>& policy_params,
                        int threads = 1);

 private:
  nn::Tensor decode(const nn::Tensor& z) const;  // [B,D] -> [B,n] (standardises z)

  const methods::LatentActionModel& model_;
  const std::vector<float>& idm_params_;
  const std::vector<float>& idm_buffers_;
  BatchData& data_;
  TrainingSetup setup_;
  nn::ParamStore store_;
  nn::Mlp mlp_;
  std::vector<float> params_;
  std::vector<float> mean_, inv_std_;
  int out_dim_ = 0;
};

}  // namespace laof::jobs
