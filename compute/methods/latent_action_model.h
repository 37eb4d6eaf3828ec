#pragma once
// Latent action models of the PROCGEN setting (reference-facts.md) and the stage-1 losses of
// every method of the paper (Sec. 4-6), one configuration switch each.
//
//   IDM:   h = ImpalaEncoder(x_idm) -> [B,F];  x_idm = concat(o_t, o_t+1)      (lapo, laof, ...)
//                                              x_idm = concat(o_t, o_t+1 - o_t) (como, como_flow)
//                                              x_idm = f_t  (flow RGB, 3 ch)    (laof_ae)
//   latent vq:       z = Linear_F->D(h), (z_q, vq_loss) = VectorQuantizerEMA(z), z_dec = z_q
//   latent gaussian: (mu, logvar) = Linear_F->2D(h), z_dec = mu + eps exp(logvar/2),
//                    kl = KL(N(mu, var) || N(0, 1)) weighted by kl_weight (paper 1e-6)
//   FDM:   o_hat = UNet(o_t, z_dec)          fdm  = mse(o_hat, o_t+1)
//          with language: UNet(o_t, concat(z_dec, e(instruction)))  (ModelConfig::text_dim)
//          laof_flowfdm: UNet(o_t, z_dec) has 6 output channels = (o_hat, f_hat)
//   flow:  f_hat = UNet(-, z_dec)            flow = mse(f_hat, f_t)     f_t = obs_sam[t]
//          laof_only_zs: UNet(o_t, z_dec)
//   pooled flow target (flow_pool = k > 0, an extension beyond the paper, see README):
//          p_t = agent_mean_k(f_t)  [B, 3k^2]: the k x k grid of cells over the image; in each
//                cell the mean colour of the pixels whose flow RGB is not black (the agent's
//                moving pixels in obs_sam), black (-0.5) where there are none
//          p_hat = Mlp_D-256-256-3k^2(z_dec)   flow = mse(p_hat, p_t)
//          k = 1 asks the latent for the agent's mean motion only, not where the agent is.
//   action decoder (laom_action, laof_action): logits = Mlp_D-192-128-64-n(z_dec), ce to a_t
//
//   method        unlabelled batch loss                 labelled batch loss (even steps)
//   lapo          fdm + vq                              -
//   como          fdm + vq                              -
//   laof          fdm + vq + w_f flow                   -
//   como_flow     fdm + vq + w_f flow                   -
//   laof_flowfdm  fdm + vq + w_f flow (both from FDM)   -
//   laof_only_z   vq + w_f flow                         -
//   laof_only_zs  vq + w_f flow                         -
//   laof_ae       vq + w_f flow                         -
//   laom_action   (1 - r)(fdm + vq)                     r (fdm + vq + ce)
//   laof_action   (1 - r)(fdm + vq + w_f flow)          r (fdm + vq + ce)
//   supervised    -                                     ce  (every step; no VQ, no decoders)
//   bc            no stage 1 (behaviour cloning: the stage-2 policy on true actions, see
//                 jobs/latent_policy.h; the model is built but never trained)
// with r = action_ratio (lambda = M / (N + M)); vq is replaced by kl_weight * kl for a
// gaussian latent. At r = 1 (every label, the authors' all-label script) every batch of the
// *_action methods is labelled and carries every term with weight 1: fdm + vq [+ w_f flow] + ce.
// `supervised` is the benchmark's ceiling: the same IDM (IMPALA encoder + linear head to the
// continuous latent z) with the action decoder on z, trained on true actions only; the probe
// reads the same z as for every other method. It draws only labelled batches. Pixels and flow
// targets are float in [-0.5, 0.5] (uint8 / 255 - 0.5), NCHW.
#include <optional>
#include <string>
#include <vector>

#include "nn/blocks/impala.h"
#include "nn/blocks/mlp.h"
#include "nn/blocks/transformer.h"
#include "nn/blocks/unet.h"
#include "nn/latent/gaussian.h"
#include "nn/latent/vq_ema.h"
#include "nn/modules.h"
#include "nn/rng.h"

namespace laof::methods {

enum class Method {
  kLapo,
  kLaof,
  kComo,
  kComoFlow,
  kLaomAction,
  kLaofAction,
  kLaofFlowFdm,
  kLaofOnlyZ,
  kLaofOnlyZs,
  kLaofAe,
  kSupervised,
  kBc,
};
const char* method_name(Method m);
// Parses "lapo", "laof", "como", "como_flow", "laom_action", "laof_action", "laof_flowfdm",
// "laof_only_z", "laof_only_zs", "laof_ae", "supervised", "bc"; throws std::invalid_argument
// listing them.
Method parse_method(const std::string& name);

enum class Latent { kVq, kGaussian };

// The stage-1 networks: the PROCGEN half's CNNs, or the LIBERO half's transformers on pixels
// (nn/blocks/transformer.h): IDM h = SpatioTemporalEncoder(o_t, o_t+1 or the CoMo
// difference), FDM o_hat = SpatialTransformerDecoder(o_t, z_dec), flow decoder f_hat =
// SpatialTransformerDecoder(-, z_dec) (or (o_t, z_dec) for laof_only_zs). The latent heads, the
// action decoder and the pooled flow head are the same for both.
enum class Backbone { kImpala, kStTransformer };

using TransformerShape = nn::TransformerDims;

struct MethodTraits {
  bool como_input = false;  // IDM sees o_t+1 - o_t
  bool flow_input = false;  // IDM sees the flow target (laof_ae)
  bool fdm = true;          // has an FDM
  bool fdm_predicts_flow = false;
  bool flow_decoder = false;
  bool flow_decoder_sees_state = false;
  bool action_decoder = false;  // alternating labelled / unlabelled batches
  bool supervised = false;      // only labelled batches, only the action loss (the ceiling)
  // No stage 1: stage 2 trains the IMPALA policy on the true action of o_t (the BC bound).
  bool behaviour_cloning = false;
};
// True when every stage-1 batch of the method is labelled: `supervised`, or an *_action
// method at action_ratio 1.
bool every_batch_labelled(const MethodTraits& t, double action_ratio);
MethodTraits traits(Method m);

struct ModelConfig {
  Method method = Method::kLaof;
  Latent latent = Latent::kVq;
  int image_size = 64;
  std::vector<int> impala_channels = {64, 128, 128};
  int impala_features = 256;
  int unet_base = 24;
  nn::VqConfig vq;  // latent_dim() = 128 by default; also the gaussian latent's dim
  float flow_weight = 1.f;
  int flow_pool = 0;  // 0: the paper's U-Net flow image; k > 0: the pooled target above
  float kl_weight = 1e-6f;
  int num_actions = 9;       // discrete action count (action decoder output)
  int action_dim = 0;        // > 0: continuous actions of this size (MSE instead of CE)
  float action_ratio = 0.f;  // r in the table above
  Backbone backbone = Backbone::kImpala;
  TransformerShape transformer;  // backbone kStTransformer
  // Language (model.language bag_of_words; tasks with instructions, `reach`): the frozen
  // text embedding e(instruction) [text_dim] of methods/text_embedding.h conditions the FDM,
  // which reads concat(z_dec, e) instead of z_dec. `instructions` is the dataset's sorted
  // vocabulary (BatchData sets it); Batch::instruction indexes it. 0: no language.
  int text_dim = 0;
  std::vector<std::string> instructions;
  int latent_dim() const { return vq.latent_dim(); }
  // The paper's PROCGEN shapes scaled by width: 1 -> IMPALA (64,128,128), U-Net base 24;
  // 0.25 -> (16,32,32), base 8.
  static ModelConfig procgen(Method m, float width);
};

// The pooled flow target above: flow [B,3,S,S] in [-0.5, 0.5] -> [B, 3k^2], S % k == 0.
nn::Tensor agent_mean_pool(const nn::Tensor& flow, int k);

struct Batch {
  nn::Tensor obs_t;              // [B,3,S,S]
  nn::Tensor obs_t1;             // [B,3,S,S]
  nn::Tensor flow;               // [B,3,S,S] flow-RGB target; undefined for methods without flow
  bool labelled = false;         // an action-labelled batch (*_action methods, even steps)
  std::vector<int> actions;      // [B] discrete labels (labelled batches; probes)
  nn::Tensor actions_cont;       // [B,A] continuous labels
  std::vector<int> instruction;  // [B] instruction ids (`reach`; the latent policy), or empty
  int size() const { return obs_t.dim(0); }
};

struct LossTerms {
  nn::Var total;
  float fdm = 0.f, vq = 0.f, flow = 0.f, action = 0.f, kl = 0.f, perplexity = 0.f;
};

class LatentActionModel {
 public:
  explicit LatentActionModel(ModelConfig cfg);
  const ModelConfig& config() const { return cfg_; }
  const MethodTraits& method_traits() const { return traits_; }
  const nn::ParamStore& store() const { return store_; }
  // Stage-1 loss of one (micro-)batch; the graph's mode decides train/eval behaviour. `noise`
  // draws the reparameterisation noise of a gaussian latent (required then in train mode).
  LossTerms loss(nn::Graph& g, const Batch& b, nn::CounterRng* noise = nullptr) const;
  // The IDM's continuous latent (pre-quantisation z, or mu for a gaussian latent): [B, D].
  nn::Var idm_latent(nn::Graph& g, const Batch& b) const;
  // The IDM encoder's features, the latent head's input (after the IMPALA encoder's last ReLU;
  // the transformer's linear read-out): [B, impala_features].
  nn::Var idm_features(nn::Graph& g, const Batch& b) const;
  // One IDM forward pass with its intermediate values: the trunk (the features' input,
  // nn::ImpalaEncoder::trunk, [B, c*h*w]; for the transformer backbone the normalised latent
  // tokens, [B, 2 dim]), the features and the latent (as idm_latent).
  struct IdmPass {
    nn::Var trunk, features, latent;
  };
  IdmPass idm_pass(nn::Graph& g, const Batch& b) const;
  // VQ perplexity of the code counts inside a (reduced) stats buffer; 0 for gaussian.
  float perplexity(const float* stats) const;
  // True when the model quantises its latent (vq latent, not `supervised`).
  bool quantised() const { return vq_.embedding >= 0; }
  // Code indices [n, G, L] of continuous latents z [n, D] under the codebook in `buffers`
  // (requires quantised()).
  std::vector<int> code_indices(const float* buffers, const nn::Tensor& z) const;

 private:
  nn::Var idm_input(nn::Graph& g, const Batch& b) const;  // [B, 6 or 3, H, W]
  ModelConfig cfg_;
  MethodTraits traits_;
  nn::ParamStore store_;
  nn::Var idm_trunk(nn::Graph& g, nn::Var x) const;       // either backbone's trunk
  nn::Var idm_from_trunk(nn::Graph& g, nn::Var t) const;  // -> [B, impala_features]
  nn::Var fdm_forward(nn::Graph& g, nn::Var state, nn::Var z) const;
  nn::Var flow_forward(nn::Graph& g, nn::Var state, nn::Var z) const;
  nn::ImpalaEncoder idm_;
  nn::SpatioTemporalEncoder idm_st_;       // backbone kStTransformer
  nn::SpatialTransformerDecoder fdm_st_;   // "
  nn::SpatialTransformerDecoder flow_st_;  // "
  nn::Linear idm_head_;                    // vq
  nn::GaussianHead gauss_;                 // gaussian
  nn::VectorQuantizerEMA vq_;
  nn::UNet fdm_;
  nn::UNet flow_;
  nn::Mlp flow_head_;  // flow_pool > 0
  nn::Mlp action_dec_;
  nn::Tensor text_table_;  // [V, text_dim] when text_dim > 0
};

}  // namespace laof::methods
