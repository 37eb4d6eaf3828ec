#pragma once
// Latent action models of the PROCGEN setting (reference-facts.md): the IDM, the VQ bottleneck,
// the FDM and (LAOF) the flow decoder, with the stage-1 losses of LAPO and LAOF.
//
//   IDM:  z = Linear_256->D(ImpalaEncoder(concat(o_t, o_t+1)))        [B,6,S,S] -> [B,D]
//   VQ:   z_q, vq_loss = VectorQuantizerEMA(z)                         (D = 128 by default)
//   FDM:  o_hat = UNet(o_t, z_q)             fdm_loss  = mse(o_hat, o_t+1)
//   flow: f_hat = UNet(-, z_q)  (LAOF only)  flow_loss = mse(f_hat, flow_rgb_masked)
//   lapo: total = fdm + vq          laof: total = fdm + vq + flow_weight * flow
// Pixels and flow targets are float in [-0.5, 0.5] (uint8 / 255 - 0.5), NCHW.
#include <string>
#include <vector>

#include "nn/blocks/impala.h"
#include "nn/blocks/unet.h"
#include "nn/latent/vq_ema.h"
#include "nn/modules.h"

namespace laof::methods {

enum class Method { kLapo, kLaof };
const char* method_name(Method m);

struct ModelConfig {
  Method method = Method::kLaof;
  int image_size = 64;
  std::vector<int> impala_channels = {64, 128, 128};
  int impala_features = 256;
  int unet_base = 24;
  nn::VqConfig vq;
  float flow_weight = 1.f;
  // The paper's PROCGEN shapes scaled by width: 1 -> IMPALA (64,128,128), U-Net base 24;
  // 0.25 -> (16,32,32), base 8.
  static ModelConfig procgen(Method m, float width);
};

struct Batch {
  nn::Tensor obs_t;   // [B,3,S,S]
  nn::Tensor obs_t1;  // [B,3,S,S]
  nn::Tensor flow;    // [B,3,S,S] flow-RGB target (LAOF); may be undefined for LAPO
  int size() const { return obs_t.dim(0); }
};

struct LossTerms {
  nn::Var total;
  float fdm = 0.f, vq = 0.f, flow = 0.f, perplexity = 0.f;
};

class LatentActionModel {
 public:
  explicit LatentActionModel(ModelConfig cfg);
  const ModelConfig& config() const { return cfg_; }
  const nn::ParamStore& store() const { return store_; }
  // Stage-1 loss of one (micro-)batch; the graph's mode decides train/eval behaviour.
  LossTerms loss(nn::Graph& g, const Batch& b) const;
  // The IDM's continuous (pre-quantisation) latent: [B, D].
  nn::Var idm_latent(nn::Graph& g, const Batch& b) const;
  // VQ perplexity of the code counts inside a (reduced) stats buffer.
  float perplexity(const float* stats) const {
    return vq_.perplexity_from_counts(stats + store_.stats.slot(vq_.counts).offset);
  }

 private:
  ModelConfig cfg_;
  nn::ParamStore store_;
  nn::ImpalaEncoder idm_;
  nn::Linear idm_head_;
  nn::VectorQuantizerEMA vq_;
  nn::UNet fdm_;
  nn::UNet flow_;
};

}  // namespace laof::methods
