#include "methods/latent_action_model.h"

#include <cmath>
#include <stdexcept>

#include "nn/ops/elementwise.h"
#include "nn/ops/loss.h"

namespace laof::methods {

const char* method_name(Method m) {
  return m == Method::kLapo ? "lapo" : "laof";
}

ModelConfig ModelConfig::procgen(Method m, float width) {
  ModelConfig c;
  c.method = m;
  c.impala_channels = {static_cast<int>(std::lround(64 * width)),
                       static_cast<int>(std::lround(128 * width)),
                       static_cast<int>(std::lround(128 * width))};
  c.unet_base = width >= 1.f ? 24 : std::max(4, static_cast<int>(std::lround(32 * width)));
  return c;
}

LatentActionModel::LatentActionModel(ModelConfig cfg) : cfg_(std::move(cfg)) {
  const int d = cfg_.vq.latent_dim();
  idm_ = nn::ImpalaEncoder(store_, "idm", 6, cfg_.impala_channels, cfg_.image_size, cfg_.image_size,
                           cfg_.impala_features);
  idm_head_ = nn::Linear(store_, "idm.head", cfg_.impala_features, d);
  vq_ = nn::VectorQuantizerEMA(store_, "vq", cfg_.vq);
  fdm_ = nn::UNet(store_, "fdm", 3, d, cfg_.unet_base, cfg_.image_size);
  if (cfg_.method == Method::kLaof)
    flow_ = nn::UNet(store_, "flow", 0, d, cfg_.unet_base, cfg_.image_size);
}

nn::Var LatentActionModel::idm_latent(nn::Graph& g, const Batch& b) const {
  nn::Var ot = g.constant(b.obs_t);
  nn::Var ot1 = g.constant(b.obs_t1);
  return idm_head_(g, idm_(g, nn::concat_channels(g, {ot, ot1})));
}

LossTerms LatentActionModel::loss(nn::Graph& g, const Batch& b) const {
  const nn::Shape img{b.size(), 3, cfg_.image_size, cfg_.image_size};
  nn::check_shape(b.obs_t, img, "batch obs_t");
  nn::check_shape(b.obs_t1, img, "batch obs_t1");
  LossTerms out;
  nn::Var z = idm_latent(g, b);
  nn::VqOutput q = vq_(g, z);
  nn::Var pred = fdm_(g, g.constant(b.obs_t), q.quantized);
  nn::Var fdm = nn::mse_loss(g, pred, g.constant(b.obs_t1));
  std::vector<nn::Var> terms{fdm, q.loss};
  std::vector<float> weights{1.f, 1.f};
  out.fdm = g.value(fdm)[0];
  out.vq = g.value(q.loss)[0];
  out.perplexity = q.perplexity;
  if (cfg_.method == Method::kLaof) {
    nn::check_shape(b.flow, img, "batch flow target");
    nn::Var f = nn::mse_loss(g, flow_(g, nn::Var{}, q.quantized), g.constant(b.flow));
    out.flow = g.value(f)[0];
    terms.push_back(f);
    weights.push_back(cfg_.flow_weight);
  }
  out.total = nn::weighted_sum(g, terms, weights);
  return out;
}

}  // namespace laof::methods
