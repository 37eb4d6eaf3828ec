#include "jobs/action_stage.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "data/window_reader.h"
#include "methods/text_embedding.h"
#include "nn/ops/loss.h"
#include "nn/optim/adamw.h"
#include "nn/safetensors.h"

namespace laof::jobs {
namespace {

constexpr uint64_t kDecoderStream = 0x646563ULL;  // "dec"
constexpr int64_t kMaxDecoderWindows = 16384;

}  // namespace

ActionStage::ActionStage(const methods::LatentActionModel& model,
                         const std::vector<float>& idm_params,
                         const std::vector<float>& idm_buffers, BatchData& data,
                         const TrainingSetup& s)
    : model_(model),
      idm_params_(idm_params),
      idm_buffers_(idm_buffers),
      data_(data),
      setup_(s),
      text_(s.model.text_dim > 0 && !data.instructions().empty()
                ? methods::text_table(data.instructions(), s.model.text_dim)
                : nn::Tensor()),
      mlp_(store_, "action_dec",
           {s.model.latent_dim() + (text_.defined() ? s.model.text_dim : 0), 192, 128, 64,
            action_outputs(s.model)}),
      params_(store_.init_params(nn::hash_u64(s.train.seed, kDecoderStream))),
      out_dim_(action_outputs(s.model)) {}

nn::Tensor ActionStage::input(const float* z, int b, const std::vector<int>& instr) const {
  const int d = setup_.model.latent_dim(), t = text_.defined() ? text_.dim(1) : 0;
  if (t > 0 && static_cast<int>(instr.size()) != b)
    throw std::logic_error("ActionStage: " + std::to_string(instr.size()) +
                           " instructions for a batch of " + std::to_string(b));
  const nn::Tensor e = t > 0 ? methods::text_rows(text_, instr) : nn::Tensor();
  nn::Tensor x = nn::Tensor::empty({b, d + t});
  for (int i = 0; i < b; ++i) {
    std::copy_n(z + static_cast<int64_t>(i) * d, d, x.data() + static_cast<int64_t>(i) * (d + t));
    if (t > 0)
      std::copy_n(e.data() + static_cast<int64_t>(i) * t, t,
                  x.data() + static_cast<int64_t>(i) * (d + t) + d);
  }
  return x;
}

DecoderResult ActionStage::train_decoder() {
  return fit(
      [&](const methods::Batch& b) { return idm_latents(model_, idm_params_, idm_buffers_, b); });
}

DecoderResult ActionStage::train_decoder_on_policy(const LatentPolicy& policy,
                                                   const std::vector<float>& policy_params) {
  return fit([&](const methods::Batch& b) {
    nn::Graph g(policy.store, policy_params.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
    return g.value(policy(g, g.constant(b.obs_t), b.instruction));
  });
}

DecoderResult ActionStage::fit(const std::function<nn::Tensor(const methods::Batch&)>& latent) {
  params_ = store_.init_params(nn::hash_u64(setup_.train.seed, kDecoderStream));
  const std::vector<data::Window> w =
      data_.windows_up_to(Pool::kLabelled, kMaxDecoderWindows, kDecoderStream);
  const int d = setup_.model.latent_dim();
  const int n = static_cast<int>(w.size());
  // Latents and labels of the labelled subset.
  std::vector<float> z(static_cast<size_t>(n) * d), yc;
  std::vector<int> y, ins;
  for (int start = 0; start < n; start += 64) {
    const std::vector<data::Window> part(w.begin() + start, w.begin() + std::min(n, start + 64));
    const methods::Batch b = data_.read(Pool::kLabelled, part);
    const nn::Tensor lat = latent(b);
    if (lat.rank() != 2 || lat.dim(0) != b.size() || lat.dim(1) != d)
      throw std::logic_error("ActionStage: a latent of shape " + nn::to_string(lat.shape()) +
                             " for a batch of " + std::to_string(b.size()) + " (want [B, " +
                             std::to_string(d) + "])");
    std::copy(lat.data(), lat.data() + lat.size(), z.begin() + static_cast<int64_t>(start) * d);
    y.insert(y.end(), b.actions.begin(), b.actions.end());
    ins.insert(ins.end(), b.instruction.begin(), b.instruction.end());
    if (b.actions_cont.defined())
      yc.insert(yc.end(), b.actions_cont.data(), b.actions_cont.data() + b.actions_cont.size());
  }
  // Standardisation (the latents' scale is arbitrary; see methods/probe.h).
  const ColumnMoments cm = column_moments(z.data(), n, d);
  mean_.assign(static_cast<size_t>(d), 0.f);
  inv_std_.assign(static_cast<size_t>(d), 1.f);
  for (int j = 0; j < d; ++j) {
    mean_[static_cast<size_t>(j)] = static_cast<float>(cm.mean[static_cast<size_t>(j)]);
    inv_std_[static_cast<size_t>(j)] =
        static_cast<float>(1.0 / std::sqrt(cm.var[static_cast<size_t>(j)] + 1e-8));
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < d; ++j) {
      float& e = z[static_cast<size_t>(i) * d + j];
      e = (e - mean_[static_cast<size_t>(j)]) * inv_std_[static_cast<size_t>(j)];
    }
  // Training.
  nn::AdamW opt(store_.params.total(), nn::AdamWConfig{});
  nn::CounterRng rng(nn::hash_u64(setup_.train.seed, kDecoderStream), {1});
  const int bs = setup_.decoder.batch_size;
  const bool discrete = setup_.model.action_dim == 0;
  auto gather = [&](const std::vector<int>& rows) {
    std::vector<float> zr(rows.size() * static_cast<size_t>(d));
    std::vector<int> ir;
    for (size_t i = 0; i < rows.size(); ++i) {
      std::copy_n(z.data() + static_cast<size_t>(rows[i]) * d, d, zr.data() + i * d);
      if (!ins.empty()) ir.push_back(ins[static_cast<size_t>(rows[i])]);
    }
    return input(zr.data(), static_cast<int>(rows.size()), ir);
  };
  std::vector<int> rows(static_cast<size_t>(bs));
  for (int64_t it = 0; it < setup_.decoder.steps; ++it) {
    for (int& r : rows) r = static_cast<int>(rng.uniform_index(static_cast<uint64_t>(n)));
    std::vector<float> g(params_.size(), 0.f);
    nn::Graph gr(store_, params_.data(), g.data(), nullptr, nullptr, nn::Mode::kTrain);
    nn::Var out = mlp_(gr, gr.constant(gather(rows)));
    nn::Var loss;
    if (discrete) {
      std::vector<int> lab;
      for (int r : rows) lab.push_back(y[static_cast<size_t>(r)]);
      loss = nn::cross_entropy(gr, out, lab);
    } else {
      nn::Tensor t = nn::Tensor::empty({bs, out_dim_});
      for (size_t i = 0; i < rows.size(); ++i)
        std::copy_n(yc.data() + static_cast<size_t>(rows[i]) * out_dim_, out_dim_,
                    t.data() + i * out_dim_);
      loss = nn::mse_loss(gr, out, gr.constant(t));
    }
    gr.backward(loss);
    opt.step(params_.data(), g.data(), setup_.decoder.lr);
  }
  // Score on the subset it was trained on.
  std::vector<int> all(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) all[static_cast<size_t>(i)] = i;
  nn::Graph gr(store_, params_.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
  const nn::Tensor out = gr.value(mlp_(gr, gr.constant(gather(all))));
  DecoderResult r;
  r.labelled_windows = n;
  if (discrete) {
    const std::vector<int> pred = nn::argmax_rows(out);
    int ok = 0;
    for (int i = 0; i < n; ++i) ok += pred[static_cast<size_t>(i)] == y[static_cast<size_t>(i)];
    r.train_score = static_cast<double>(ok) / n;
  } else {
    double se = 0;
    for (int64_t i = 0; i < out.size(); ++i)
      se += (out[i] - yc[static_cast<size_t>(i)]) * (out[i] - yc[static_cast<size_t>(i)]);
    r.train_score = se / static_cast<double>(out.size());
  }
  return r;
}

nn::Tensor ActionStage::decode(const nn::Tensor& zin, const std::vector<int>& instr) const {
  const int b = zin.dim(0), d = zin.dim(1);
  std::vector<float> z(static_cast<size_t>(b) * d);
  for (int i = 0; i < b; ++i)
    for (int j = 0; j < d; ++j)
      z[static_cast<size_t>(i) * d + j] =
          (zin[static_cast<int64_t>(i) * d + j] - mean_[static_cast<size_t>(j)]) *
          inv_std_[static_cast<size_t>(j)];
  nn::Graph gr(store_, params_.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
  return gr.value(mlp_(gr, gr.constant(input(z.data(), b, instr))));
}

ActionScore ActionStage::test_score(const LatentPolicy& policy,
                                    const std::vector<float>& policy_params, int64_t max) {
  if (mean_.empty()) throw std::logic_error("ActionStage::test_score before train_decoder");
  return score_actions(data_, Pool::kTest, max, kDecoderStream, [&](const methods::Batch& b) {
    nn::Graph g(policy.store, policy_params.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
    return decode(g.value(policy(g, g.constant(b.obs_t), b.instruction)), b.instruction);
  });
}

RolloutGroupResult ActionStage::rollout_group(const LatentPolicy& policy,
                                              const std::vector<float>& policy_params, int group) {
  if (mean_.empty()) throw std::logic_error("ActionStage::rollout_group before a decoder");
  return jobs::rollout_group(
      data_, setup_,
      [&](const nn::Tensor& obs, const std::vector<int>& instr) {
        nn::Graph g(policy.store, policy_params.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
        return decode(g.value(policy(g, g.constant(obs), instr)), instr);
      },
      group);
}

void ActionStage::save(const std::string& path) const {
  if (mean_.empty()) throw std::logic_error("ActionStage::save before a decoder was fitted");
  nn::SafetensorsFile f;
  f.metadata["format"] = "laof-action-decoder";
  f.tensors.push_back(
      nn::f32_tensor("params", {static_cast<int64_t>(params_.size())}, params_.data()));
  f.tensors.push_back(nn::f32_tensor("mean", {static_cast<int64_t>(mean_.size())}, mean_.data()));
  f.tensors.push_back(
      nn::f32_tensor("inv_std", {static_cast<int64_t>(inv_std_.size())}, inv_std_.data()));
  nn::write_safetensors(path, f);
}

void ActionStage::load(const std::string& path) {
  const nn::SafetensorsFile f = nn::read_safetensors(path);
  const auto it = f.metadata.find("format");
  if (it == f.metadata.end() || it->second != "laof-action-decoder")
    throw std::runtime_error(path + ": not an action decoder file");
  const int64_t np = static_cast<int64_t>(params_.size()), d = setup_.model.latent_dim();
  try {
    nn::copy_f32(f.at("params"), {np}, params_.data());
    mean_.resize(static_cast<size_t>(d));
    inv_std_.resize(static_cast<size_t>(d));
    nn::copy_f32(f.at("mean"), {d}, mean_.data());
    nn::copy_f32(f.at("inv_std"), {d}, inv_std_.data());
  } catch (const std::exception& e) {
    mean_.clear();
    throw std::runtime_error(path + ": " + e.what() + " (a decoder of another spec?)");
  }
}

RolloutResult ActionStage::rollout(const LatentPolicy& policy,
                                   const std::vector<float>& policy_params, int threads) {
  if (mean_.empty()) throw std::logic_error("ActionStage::rollout before train_decoder");
  return run_rollouts(
      data_, setup_,
      [&](const nn::Tensor& obs, const std::vector<int>& instr) {
        nn::Graph g(policy.store, policy_params.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
        return decode(g.value(policy(g, g.constant(obs), instr)), instr);
      },
      threads);
}

}  // namespace laof::jobs
