#include "jobs/action_stage.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include "data/window_reader.h"
#include "envs/env.h"
#include "nn/ops/loss.h"
#include "nn/optim/adamw.h"

namespace laof::jobs {
namespace {

constexpr uint64_t kDecoderStream = 0x646563ULL;  // "dec"
constexpr int64_t kMaxDecoderWindows = 16384;

int out_dim_of(const methods::ModelConfig& m) {
  return m.action_dim > 0 ? m.action_dim : m.num_actions;
}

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
      mlp_(store_, "action_dec", {s.model.latent_dim(), 192, 128, 64, out_dim_of(s.model)}),
      params_(store_.init_params(nn::hash_u64(s.train.seed, kDecoderStream))),
      out_dim_(out_dim_of(s.model)) {}

DecoderResult ActionStage::train_decoder() {
  const std::vector<data::Window> w =
      data_.windows_up_to(Pool::kLabelled, kMaxDecoderWindows, kDecoderStream);
  const int d = setup_.model.latent_dim();
  const int n = static_cast<int>(w.size());
  // Latents and labels of the labelled subset.
  std::vector<float> z(static_cast<size_t>(n) * d), yc;
  std::vector<int> y;
  for (int start = 0; start < n; start += 64) {
    const std::vector<data::Window> part(w.begin() + start, w.begin() + std::min(n, start + 64));
    const methods::Batch b = data_.read(Pool::kLabelled, part);
    const nn::Tensor lat = idm_latents(model_, idm_params_, idm_buffers_, b);
    std::copy(lat.data(), lat.data() + lat.size(), z.begin() + static_cast<int64_t>(start) * d);
    y.insert(y.end(), b.actions.begin(), b.actions.end());
    if (b.actions_cont.defined())
      yc.insert(yc.end(), b.actions_cont.data(), b.actions_cont.data() + b.actions_cont.size());
  }
  // Standardisation (the latents' scale is arbitrary; see methods/probe.h).
  mean_.assign(static_cast<size_t>(d), 0.f);
  inv_std_.assign(static_cast<size_t>(d), 1.f);
  for (int j = 0; j < d; ++j) {
    double m = 0, v = 0;
    for (int i = 0; i < n; ++i) m += z[static_cast<size_t>(i) * d + j];
    m /= n;
    for (int i = 0; i < n; ++i) {
      const double e = z[static_cast<size_t>(i) * d + j] - m;
      v += e * e;
    }
    mean_[static_cast<size_t>(j)] = static_cast<float>(m);
    inv_std_[static_cast<size_t>(j)] = static_cast<float>(1.0 / std::sqrt(v / n + 1e-8));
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
    nn::Tensor x = nn::Tensor::empty({static_cast<int>(rows.size()), d});
    for (size_t i = 0; i < rows.size(); ++i)
      std::copy_n(z.data() + static_cast<size_t>(rows[i]) * d, d, x.data() + i * d);
    return x;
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

nn::Tensor ActionStage::decode(const nn::Tensor& zin) const {
  const int b = zin.dim(0), d = zin.dim(1);
  nn::Tensor z = nn::Tensor::empty({b, d});
  for (int i = 0; i < b; ++i)
    for (int j = 0; j < d; ++j)
      z[static_cast<int64_t>(i) * d + j] =
          (zin[static_cast<int64_t>(i) * d + j] - mean_[static_cast<size_t>(j)]) *
          inv_std_[static_cast<size_t>(j)];
  nn::Graph gr(store_, params_.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
  return gr.value(mlp_(gr, gr.constant(z)));
}

RolloutResult ActionStage::rollout(const LatentPolicy& policy,
                                   const std::vector<float>& policy_params) {
  if (mean_.empty()) throw std::logic_error("ActionStage::rollout before train_decoder");
  const data::Manifest& man = data_.dataset().manifest();
  if (man.env.empty())
    throw std::invalid_argument(data_.dataset().dir() +
                                ": the manifest names no environment; rollouts need one");
  const envs::Knobs knobs = envs::knobs_from_map(man.knobs);
  const int E = setup_.decoder.episodes;
  if (E <= 0) throw std::invalid_argument("decoder.episodes must be positive");
  std::vector<std::unique_ptr<envs::Env>> env;
  for (int i = 0; i < E; ++i) {
    env.push_back(envs::make_env(man.env, knobs));
    env.back()->set_ground_truth(false);
    env.back()->reset(setup_.decoder.rollout_seed + static_cast<uint64_t>(i));
  }
  const envs::Env& first = *env.front();
  const int S = first.obs_size();
  if (S != setup_.model.image_size)
    throw std::invalid_argument("environment " + man.env + " renders " + std::to_string(S) +
                                " px but the model takes " +
                                std::to_string(setup_.model.image_size));
  const bool discrete = first.action_space().discrete;
  const int limit = setup_.decoder.max_episode_steps;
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
    const std::vector<std::string>& vocab = data_.instructions();
    for (int k = 0; k < B && !vocab.empty(); ++k) {
      const std::string text =
          env[static_cast<size_t>(live[static_cast<size_t>(k)])]->instruction();
      const auto it = std::lower_bound(vocab.begin(), vocab.end(), text);
      instr.push_back(it != vocab.end() && *it == text ? static_cast<int>(it - vocab.begin()) : -1);
    }
    nn::Graph g(policy.store, policy_params.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
    const nn::Tensor z = g.value(policy(g, g.constant(obs), instr));
    const nn::Tensor a = decode(z);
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

}  // namespace laof::jobs
