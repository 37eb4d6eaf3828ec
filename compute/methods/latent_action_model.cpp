#include "methods/latent_action_model.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "methods/text_embedding.h"
#include "nn/ops/elementwise.h"
#include "nn/ops/loss.h"

namespace laof::methods {
namespace {
struct MethodName {
  Method m;
  const char* name;
};
constexpr MethodName kMethods[] = {
    {Method::kLapo, "lapo"},
    {Method::kLaof, "laof"},
    {Method::kComo, "como"},
    {Method::kComoFlow, "como_flow"},
    {Method::kLaomAction, "laom_action"},
    {Method::kLaofAction, "laof_action"},
    {Method::kLaofFlowFdm, "laof_flowfdm"},
    {Method::kLaofOnlyZ, "laof_only_z"},
    {Method::kLaofOnlyZs, "laof_only_zs"},
    {Method::kLaofAe, "laof_ae"},
    {Method::kSupervised, "supervised"},
    {Method::kBc, "bc"},
};
}  // namespace

const char* method_name(Method m) {
  for (const auto& e : kMethods)
    if (e.m == m) return e.name;
  return "?";
}

Method parse_method(const std::string& name) {
  std::string all;
  for (const auto& e : kMethods) {
    if (name == e.name) return e.m;
    all += std::string(all.empty() ? "" : ", ") + e.name;
  }
  throw std::invalid_argument("unknown method '" + name + "' (one of: " + all + ")");
}

MethodTraits traits(Method m) {
  MethodTraits t;
  switch (m) {
    case Method::kLapo:
      break;
    case Method::kComo:
      t.como_input = true;
      break;
    case Method::kLaof:
      t.flow_decoder = true;
      break;
    case Method::kComoFlow:
      t.como_input = true;
      t.flow_decoder = true;
      break;
    case Method::kLaomAction:
      t.action_decoder = true;
      break;
    case Method::kLaofAction:
      t.action_decoder = true;
      t.flow_decoder = true;
      break;
    case Method::kLaofFlowFdm:
      t.fdm_predicts_flow = true;  // the FDM has 6 output channels: (o_t+1, f_t)
      break;
    case Method::kLaofOnlyZ:
      t.fdm = false;
      t.flow_decoder = true;
      break;
    case Method::kLaofOnlyZs:
      t.fdm = false;
      t.flow_decoder = true;
      t.flow_decoder_sees_state = true;
      break;
    case Method::kLaofAe:
      t.fdm = false;
      t.flow_decoder = true;
      t.flow_input = true;
      break;
    case Method::kSupervised:
      t.fdm = false;
      t.action_decoder = true;
      t.supervised = true;
      break;
    case Method::kBc:
      t.fdm = false;
      t.behaviour_cloning = true;
      break;
  }
  return t;
}

bool every_batch_labelled(const MethodTraits& t, double action_ratio) {
  return t.supervised || (t.action_decoder && action_ratio >= 1.0);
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

nn::Tensor agent_mean_pool(const nn::Tensor& flow, int k) {
  const int B = flow.dim(0), S = flow.dim(2);
  if (flow.dim(1) != 3 || flow.dim(3) != S || k < 1 || S % k != 0)
    throw std::invalid_argument("agent_mean_pool: flow must be [B,3,S,S] with S % k == 0");
  const int c = S / k;
  const int64_t plane = static_cast<int64_t>(S) * S;
  nn::Tensor out = nn::Tensor::empty({B, 3 * k * k});
  for (int b = 0; b < B; ++b) {
    const float* f = flow.data() + static_cast<int64_t>(b) * 3 * plane;
    for (int cy = 0; cy < k; ++cy)
      for (int cx = 0; cx < k; ++cx) {
        double sum[3] = {0, 0, 0};
        int n = 0;
        for (int y = cy * c; y < (cy + 1) * c; ++y)
          for (int x = cx * c; x < (cx + 1) * c; ++x) {
            const int64_t p = static_cast<int64_t>(y) * S + x;
            const float r = f[p], gg = f[plane + p], bl = f[2 * plane + p];
            if (std::max({r, gg, bl}) <= -0.5f + 0.5f / 255.f) continue;  // black: no motion
            sum[0] += r;
            sum[1] += gg;
            sum[2] += bl;
            ++n;
          }
        for (int ch = 0; ch < 3; ++ch)
          out[static_cast<int64_t>(b) * 3 * k * k + (static_cast<int64_t>(ch) * k + cy) * k + cx] =
              n ? static_cast<float>(sum[ch] / n) : -0.5f;
      }
  }
  return out;
}

LatentActionModel::LatentActionModel(ModelConfig cfg)
    : cfg_(std::move(cfg)), traits_(traits(cfg_.method)) {
  const int d = cfg_.latent_dim();
  if (traits_.action_decoder && (cfg_.action_ratio <= 0.f || cfg_.action_ratio > 1.f))
    throw std::invalid_argument(std::string(method_name(cfg_.method)) +
                                ": action_ratio must be in (0, 1], got " +
                                std::to_string(cfg_.action_ratio));
  if (cfg_.text_dim < 0)
    throw std::invalid_argument("text_dim must be >= 0, got " + std::to_string(cfg_.text_dim));
  if (cfg_.text_dim > 0 && cfg_.instructions.empty())
    throw std::invalid_argument(
        "a model with language needs the dataset's instructions (ModelConfig::instructions)");
  if (cfg_.text_dim > 0) text_table_ = text_table(cfg_.instructions, cfg_.text_dim);
  const int d_fdm = d + cfg_.text_dim;  // the FDM's latent input
  const bool st = cfg_.backbone == Backbone::kStTransformer;
  const TransformerShape& ts = cfg_.transformer;
  if (st && traits_.flow_input)
    throw std::invalid_argument(std::string(method_name(cfg_.method)) +
                                ": the st_transformer IDM reads two frames; this method's IDM "
                                "reads one flow image (use backbone impala)");
  if (st) {
    nn::SpatioTemporalConfig c;
    c.frame_channels = 3;
    c.image_size = cfg_.image_size;
    c.t = ts;
    c.features = cfg_.impala_features;
    idm_st_ = nn::SpatioTemporalEncoder(store_, "idm", c);
  } else {
    idm_ = nn::ImpalaEncoder(store_, "idm", traits_.flow_input ? 3 : 6, cfg_.impala_channels,
                             cfg_.image_size, cfg_.image_size, cfg_.impala_features);
  }
  auto decoder = [&](const std::string& name, int state, int out, int latent) {
    nn::SpatialDecoderConfig c;
    c.state_channels = state;
    c.latent = latent;
    c.out_channels = out;
    c.image_size = cfg_.image_size;
    c.t = ts;
    return nn::SpatialTransformerDecoder(store_, name, c);
  };
  if (traits_.supervised) {
    idm_head_ = nn::Linear(store_, "idm.head", cfg_.impala_features, d);
  } else if (cfg_.latent == Latent::kVq) {
    idm_head_ = nn::Linear(store_, "idm.head", cfg_.impala_features, d);
    vq_ = nn::VectorQuantizerEMA(store_, "vq", cfg_.vq);
  } else {
    gauss_ = nn::GaussianHead(store_, "idm.gauss", cfg_.impala_features, d);
  }
  if (traits_.fdm && st)
    fdm_st_ = decoder("fdm", 3, traits_.fdm_predicts_flow ? 6 : 3, d_fdm);
  else if (traits_.fdm)
    fdm_ = nn::UNet(store_, "fdm", 3, d_fdm, cfg_.unet_base, cfg_.image_size,
                    traits_.fdm_predicts_flow ? 6 : 3);
  if (cfg_.flow_pool < 0 || (cfg_.flow_pool > 0 && cfg_.image_size % cfg_.flow_pool != 0))
    throw std::invalid_argument("flow_pool " + std::to_string(cfg_.flow_pool) +
                                " must be >= 0 and divide image_size " +
                                std::to_string(cfg_.image_size));
  if (cfg_.flow_pool > 0 && (!traits_.flow_decoder || traits_.flow_decoder_sees_state))
    throw std::invalid_argument(std::string(method_name(cfg_.method)) +
                                ": flow_pool needs a flow decoder that sees only the latent");
  if (traits_.flow_decoder && cfg_.flow_pool > 0)
    flow_head_ = nn::Mlp(store_, "flow_head", {d, 256, 256, 3 * cfg_.flow_pool * cfg_.flow_pool});
  else if (traits_.flow_decoder && st)
    flow_st_ = decoder("flow", traits_.flow_decoder_sees_state ? 3 : 0, 3, d);
  else if (traits_.flow_decoder)
    flow_ = nn::UNet(store_, "flow", traits_.flow_decoder_sees_state ? 3 : 0, d, cfg_.unet_base,
                     cfg_.image_size);
  if (traits_.action_decoder)
    action_dec_ =
        nn::Mlp(store_, "action_dec",
                {d, 192, 128, 64, cfg_.action_dim > 0 ? cfg_.action_dim : cfg_.num_actions});
}

nn::Var LatentActionModel::idm_input(nn::Graph& g, const Batch& b) const {
  if (traits_.flow_input) return g.constant(b.flow);
  nn::Var ot = g.constant(b.obs_t);
  nn::Var ot1 = g.constant(b.obs_t1);
  nn::Var second = traits_.como_input ? nn::sub(g, ot1, ot) : ot1;
  return nn::concat_channels(g, {ot, second});
}

nn::Var LatentActionModel::idm_trunk(nn::Graph& g, nn::Var x) const {
  return cfg_.backbone == Backbone::kStTransformer ? idm_st_.trunk(g, x) : idm_.trunk(g, x);
}

nn::Var LatentActionModel::idm_from_trunk(nn::Graph& g, nn::Var t) const {
  return cfg_.backbone == Backbone::kStTransformer ? idm_st_.from_trunk(g, t)
                                                   : idm_.from_trunk(g, t);
}

nn::Var LatentActionModel::fdm_forward(nn::Graph& g, nn::Var state, nn::Var z) const {
  return cfg_.backbone == Backbone::kStTransformer ? fdm_st_(g, state, z) : fdm_(g, state, z);
}

nn::Var LatentActionModel::flow_forward(nn::Graph& g, nn::Var state, nn::Var z) const {
  return cfg_.backbone == Backbone::kStTransformer ? flow_st_(g, state, z) : flow_(g, state, z);
}

nn::Var LatentActionModel::idm_features(nn::Graph& g, const Batch& b) const {
  return idm_from_trunk(g, idm_trunk(g, idm_input(g, b)));
}

LatentActionModel::IdmPass LatentActionModel::idm_pass(nn::Graph& g, const Batch& b) const {
  IdmPass p;
  p.trunk = idm_trunk(g, idm_input(g, b));
  p.features = idm_from_trunk(g, p.trunk);
  p.latent = traits_.supervised || cfg_.latent == Latent::kVq
                 ? idm_head_(g, p.features)
                 : gauss_(g, p.features, nn::Tensor()).mu;
  return p;
}

nn::Var LatentActionModel::idm_latent(nn::Graph& g, const Batch& b) const {
  return idm_pass(g, b).latent;
}

float LatentActionModel::perplexity(const float* stats) const {
  if (traits_.supervised || cfg_.latent != Latent::kVq) return 0.f;
  return vq_.perplexity_from_counts(stats + store_.stats.slot(vq_.counts).offset);
}

std::vector<int> LatentActionModel::code_indices(const float* buffers, const nn::Tensor& z) const {
  if (!quantised()) throw std::logic_error("code_indices: the model has no codebook");
  nn::check_shape(z, {z.dim(0), cfg_.latent_dim()}, "code_indices z");
  return vq_.assign(buffers, z.data(), z.dim(0), store_);
}

LossTerms LatentActionModel::loss(nn::Graph& g, const Batch& b, nn::CounterRng* noise) const {
  const int n = b.size();
  const nn::Shape img{n, 3, cfg_.image_size, cfg_.image_size};
  nn::check_shape(b.obs_t, img, "batch obs_t");
  nn::check_shape(b.obs_t1, img, "batch obs_t1");
  const float r = cfg_.action_ratio;
  // Labelled batches of the *_action methods carry no flow term (reference-facts.md), except
  // at r = 1, where every batch is labelled and carries every term (the all-label script).
  const bool all_labelled = every_batch_labelled(traits_, r);
  const bool labelled = traits_.action_decoder && (b.labelled || all_labelled);
  const bool use_flow =
      (traits_.flow_decoder || traits_.fdm_predicts_flow) && (!labelled || all_labelled);
  if (use_flow || traits_.flow_input) nn::check_shape(b.flow, img, "batch flow target");
  const float batch_weight = !traits_.action_decoder || all_labelled ? 1.f : labelled ? r : 1.f - r;
  LossTerms out;
  std::vector<nn::Var> terms;
  std::vector<float> weights;
  auto add_term = [&](nn::Var v, float w, float* log) {
    *log = g.value(v)[0];
    terms.push_back(v);
    weights.push_back(batch_weight * w);
  };
  // Latent.
  nn::Var h = idm_features(g, b);
  nn::Var z_dec;
  if (traits_.supervised) {
    z_dec = idm_head_(g, h);
  } else if (cfg_.latent == Latent::kVq) {
    nn::VqOutput q = vq_(g, idm_head_(g, h));
    z_dec = q.quantized;
    out.perplexity = q.perplexity;
    add_term(q.loss, 1.f, &out.vq);
  } else {
    nn::Tensor eps;
    if (g.training()) {
      if (noise == nullptr)
        throw std::invalid_argument("gaussian latent: training needs a noise RNG");
      eps = nn::Tensor::empty({n, cfg_.latent_dim()});
      for (int64_t i = 0; i < eps.size(); ++i) eps[i] = noise->normal();
    }
    nn::GaussianOutput o = gauss_(g, h, eps);
    z_dec = o.z;
    add_term(o.kl, cfg_.kl_weight, &out.kl);
  }
  // Decoders.
  if (traits_.fdm) {
    nn::Var z_fdm = z_dec;
    if (cfg_.text_dim > 0) {
      if (static_cast<int>(b.instruction.size()) != n)
        throw std::invalid_argument("model with language: the batch has " +
                                    std::to_string(b.instruction.size()) + " instruction ids for " +
                                    std::to_string(n) + " windows");
      z_fdm = nn::concat_channels(g, {z_dec, g.constant(text_rows(text_table_, b.instruction))});
    }
    nn::Var pred = fdm_forward(g, g.constant(b.obs_t), z_fdm);
    nn::Var frame = traits_.fdm_predicts_flow ? nn::slice_channels(g, pred, 0, 3) : pred;
    add_term(nn::mse_loss(g, frame, g.constant(b.obs_t1)), 1.f, &out.fdm);
    if (traits_.fdm_predicts_flow && use_flow)
      add_term(nn::mse_loss(g, nn::slice_channels(g, pred, 3, 6), g.constant(b.flow)),
               cfg_.flow_weight, &out.flow);
  }
  if (traits_.flow_decoder && use_flow && cfg_.flow_pool > 0) {
    add_term(
        nn::mse_loss(g, flow_head_(g, z_dec), g.constant(agent_mean_pool(b.flow, cfg_.flow_pool))),
        cfg_.flow_weight, &out.flow);
  } else if (traits_.flow_decoder && use_flow) {
    nn::Var state = traits_.flow_decoder_sees_state ? g.constant(b.obs_t) : nn::Var{};
    add_term(nn::mse_loss(g, flow_forward(g, state, z_dec), g.constant(b.flow)), cfg_.flow_weight,
             &out.flow);
  }
  if (labelled) {
    nn::Var logits = action_dec_(g, z_dec);
    nn::Var a;
    if (cfg_.action_dim > 0) {
      nn::check_shape(b.actions_cont, {n, cfg_.action_dim}, "batch continuous actions");
      a = nn::mse_loss(g, logits, g.constant(b.actions_cont));
    } else {
      a = nn::cross_entropy(g, logits, b.actions);
    }
    add_term(a, 1.f, &out.action);
  }
  out.total = nn::weighted_sum(g, terms, weights);
  return out;
}

}  // namespace laof::methods
