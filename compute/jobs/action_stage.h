#pragma once
// Stage 3: an action decoder on the labelled subset, composed with the latent policy into a
// state -> action policy, and rollouts in the dataset's environment.
//
//   decoder  d(z) = Mlp_D-192-128-64-n(z)   (reference-facts.md; n actions or action dims)
//            with language (model.language bag_of_words, a task with instructions):
//            d(z, e) = Mlp_(D+text_dim)-192-128-64-n(concat(z, e(instruction))), e the frozen
//            text embedding the FDM and the policy read (methods/text_embedding.h; 0 for an
//            instruction outside the training vocabulary)
//            trained on (z_t, a_t) over every window of the labelled subset, inputs
//            standardised with the subset's mean and std; cross-entropy (discrete) or MSE
//            (continuous); AdamW `decoder.lr`, batches of `decoder.batch_size` drawn with the
//            counter RNG. z_t is one of (`decoder.input`)
//              idm     the frozen IDM's continuous latent of (o_t, o_t+1) (latent_policy.h
//                      idm_latents): train_decoder()
//              policy  the latent policy's output pi(o_t), what the decoder reads at rollout
//                      (the paper, Sec. 4.1): train_decoder_on_policy()
//   policy   a_t = argmax d(pi(o_t))  (discrete)  or  clip(d(pi(o_t)), -1, 1)  (continuous)
//   rollouts jobs/rollout.h (run_rollouts with scores d(pi(o_t)))
// Deviations from the paper: PROCGEN's stage 3 was PPO (not built); with input idm the decoder
// is fitted on the IDM's latent and fed the policy's at rollout (the policy was distilled to
// match it); without model.language the decoder does not see the instruction.
#include <cstdint>
#include <functional>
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
  DecoderResult train_decoder();  // on the IDM's latents
  // On the policy's latents pi(o_t) with these parameters (the paper's decoder).
  DecoderResult train_decoder_on_policy(const LatentPolicy& policy,
                                        const std::vector<float>& policy_params);
  // The composed policy d(pi(o_t)) scored offline on distinct test windows (score_actions,
  // at most `max`): the number to set beside bc_test_score.
  ActionScore test_score(const LatentPolicy& policy, const std::vector<float>& policy_params,
                         int64_t max);
  // Rolls out argmax d(pi(o_t)) with the stage-2 policy parameters.
  RolloutResult rollout(const LatentPolicy& policy, const std::vector<float>& policy_params,
                        int threads = 1);
  // Rollout group g of rollout() alone (the service spreads the groups over its workers).
  RolloutGroupResult rollout_group(const LatentPolicy& policy,
                                   const std::vector<float>& policy_params, int group);
  // The fitted decoder (parameters, standardisation) as a safetensors file, written
  // atomically, and read back into a stage of the same spec (throws std::runtime_error naming
  // the file for another shape).
  void save(const std::string& path) const;
  void load(const std::string& path);

 private:
  // Fits the decoder on the labelled subset, z_t = latent(batch of labelled windows).
  DecoderResult fit(const std::function<nn::Tensor(const methods::Batch&)>& latent);
  // [B,D] (and instruction ids [B] with language) -> [B,n] (standardises z).
  nn::Tensor decode(const nn::Tensor& z, const std::vector<int>& instr) const;
  // The MLP's input [B, D (+ text_dim)] of standardised latents z [B*D] and instruction ids.
  nn::Tensor input(const float* z, int b, const std::vector<int>& instr) const;

  const methods::LatentActionModel& model_;
  const std::vector<float>& idm_params_;
  const std::vector<float>& idm_buffers_;
  BatchData& data_;
  TrainingSetup setup_;
  nn::Tensor text_;  // [V, text_dim] with language, else undefined
  nn::ParamStore store_;
  nn::Mlp mlp_;
  std::vector<float> params_;
  std::vector<float> mean_, inv_std_;
  int out_dim_ = 0;
};

}  // namespace laof::jobs
