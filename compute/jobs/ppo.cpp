#include "jobs/ppo.h"

#include <google/protobuf/text_format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "data/window_reader.h"
#include "envs/env.h"
#include "io/atomic_file.h"
#include "io/run_log.h"
#include "io/sha256.h"
#include "nn/checkpoint.h"
#include "nn/optim/clip.h"
#include "nn/parallel.h"

namespace laof::jobs {
namespace {

constexpr uint64_t kActStream = 0x707061637400ULL;        // "ppoact"
constexpr uint64_t kShuffleStream = 0x70706f73687566ULL;  // "pposhuf"
constexpr uint64_t kEpisodeStream = 0x70706f657073ULL;    // "ppoeps"
constexpr uint64_t kInitStream = 0x70706f696e6974ULL;     // "ppoinit"

class TaskEnv : public PpoEnv {
 public:
  TaskEnv(const std::string& name, const envs::Knobs& knobs, int limit)
      : env_(envs::make_env(name, knobs)), limit_(limit) {
    env_->set_ground_truth(false);
  }
  void reset(uint64_t seed) override { env_->reset(seed); }
  void observe(float* chw) const override {
    const int S = env_->obs_size();
    data::to_nchw_float(env_->obs().data(), 1, S, S, 3, chw);
  }
  Step step(int action) override {
    const envs::StepResult r = env_->step(action);
    return {r.reward, r.done || (limit_ > 0 && env_->t() >= limit_)};
  }
  double episode_return() const override { return env_->episode_return(); }
  int obs_size() const { return env_->obs_size(); }
  bool discrete() const { return env_->action_space().discrete; }

 private:
  std::unique_ptr<envs::Env> env_;
  int limit_;
};

// Inverse CDF of softmax(logp row) at u in [0, 1).
int sample(const float* logp, int a, float u) {
  double cum = 0.0;
  for (int j = 0; j < a; ++j) {
    cum += std::exp(static_cast<double>(logp[j]));
    if (u < cum) return j;
  }
  return a - 1;
}

}  // namespace

PpoEnvFactory task_env_factory(const std::string& env,
                               const std::map<std::string, std::string>& knobs,
                               int max_episode_steps) {
  const envs::Knobs k = envs::knobs_from_map(knobs);
  {
    TaskEnv probe(env, k, max_episode_steps);  // throws for an unknown task
    if (!probe.discrete())
      throw std::invalid_argument("ppo: task " + env +
                                  " has continuous actions; PPO here is for discrete tasks");
  }
  return [env, k, max_episode_steps] {
    return std::unique_ptr<PpoEnv>(new TaskEnv(env, k, max_episode_steps));
  };
}

PpoNet::PpoNet(const methods::ModelConfig& cfg, int num_actions)
    : encoder(store, "policy", 3, cfg.impala_channels, cfg.image_size, cfg.image_size,
              cfg.impala_features),
      head(store, "policy.head", cfg.impala_features, cfg.latent_dim()),
      actor(store, "ppo.actor", cfg.latent_dim(), num_actions),
      critic(store, "ppo.critic", cfg.impala_features, 1) {}

PpoNet::Out PpoNet::operator()(nn::Graph& g, nn::Var obs) const {
  const nn::Var h = encoder(g, obs);
  return {actor(g, head(g, h)), critic(g, h)};
}

Ppo::Ppo(const methods::ModelConfig& cfg, int num_actions, const PpoConfig& c, PpoEnvFactory make,
         int threads)
    : net_(cfg, num_actions),
      cfg_(c),
      threads_(std::max(1, threads)),
      num_actions_(num_actions),
      size_(cfg.image_size),
      obs_numel_(3 * cfg.image_size * cfg.image_size) {
  if (c.envs <= 0 || c.horizon <= 0 || c.epochs <= 0 || c.minibatches <= 0 || c.micro_shards <= 0 ||
      c.iterations <= 0 || !(c.lr > 0.f) || num_actions <= 0)
    throw std::invalid_argument(
        "ppo: envs, horizon, epochs, minibatches, micro_shards, iterations, lr and the action "
        "count must be positive");
  const int64_t n = samples_per_iteration();
  if (n % c.minibatches != 0 || (n / c.minibatches) % c.micro_shards != 0)
    throw std::invalid_argument("ppo: envs * horizon = " + std::to_string(n) +
                                " samples do not split into " + std::to_string(c.minibatches) +
                                " minibatches of " + std::to_string(c.micro_shards) +
                                " equal micro-shards");
  params_ = net_.store.init_params(nn::hash_u64(c.seed, kInitStream));
  const nn::Slot& w = net_.store.params.slot(net_.actor.w);
  for (int64_t i = 0; i < w.size; ++i) params_[static_cast<size_t>(w.offset + i)] *= 0.01f;
  const nn::Slot& b = net_.store.params.slot(net_.actor.b);
  std::fill_n(params_.begin() + b.offset, b.size, 0.f);
  adam_ = nn::AdamW(net_.store.params.total(), nn::AdamWConfig{0.9f, 0.999f, 1e-5f, 0.f});
  for (int e = 0; e < c.envs; ++e) {
    env_.push_back(make());
    env_.back()->reset(nn::hash_u64(nn::hash_u64(c.seed, kEpisodeStream), nn::hash_u64(e, 0)));
  }
  episodes_begun_.assign(static_cast<size_t>(c.envs), 1);
  obs_.resize(static_cast<size_t>(n) * obs_numel_);
  for (auto* v : {&logp_, &value_, &reward_, &adv_, &ret_}) v->resize(static_cast<size_t>(n));
  action_.resize(static_cast<size_t>(n));
  done_.resize(static_cast<size_t>(n));
  bootstrap_.resize(static_cast<size_t>(c.envs));
}

int Ppo::load_by_name(const nn::ParamStore& from, const std::vector<float>& params) {
  if (static_cast<int64_t>(params.size()) != from.params.total())
    throw std::invalid_argument("ppo: " + std::to_string(params.size()) +
                                " parameters for a layout of " +
                                std::to_string(from.params.total()));
  int copied = 0;
  for (const nn::Slot& s : from.params.slots()) {
    const int id = net_.store.params.find(s.name);
    if (id < 0) continue;
    const nn::Slot& t = net_.store.params.slot(id);
    if (t.size != s.size)
      throw std::invalid_argument("ppo: slot " + s.name + " has " + std::to_string(s.size) +
                                  " values in the checkpoint, " + std::to_string(t.size) +
                                  " in the network (another model size?)");
    std::copy_n(params.begin() + s.offset, s.size, params_.begin() + t.offset);
    ++copied;
  }
  return copied;
}

nn::Tensor Ppo::logits(const nn::Tensor& obs) const {
  nn::Graph g(net_.store, params_.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
  return g.value(net_(g, g.constant(obs)).logits);
}

void Ppo::collect() {
  const int E = cfg_.envs, H = cfg_.horizon, A = num_actions_;
  const int groups = (E + kRolloutGroup - 1) / kRolloutGroup;
  group_ended_.assign(static_cast<size_t>(groups), {});
  const uint64_t act_seed = nn::hash_u64(cfg_.seed, kActStream);
  const uint64_t ep_seed = nn::hash_u64(cfg_.seed, kEpisodeStream);
  nn::parallel_for(groups, threads_, [&](int gi) {
    const int first = gi * kRolloutGroup, count = std::min(kRolloutGroup, E - first);
    nn::Tensor obs = nn::Tensor::empty({count, 3, size_, size_});
    auto forward = [&] {
      for (int k = 0; k < count; ++k)
        env_[static_cast<size_t>(first + k)]->observe(obs.data() +
                                                      static_cast<int64_t>(k) * obs_numel_);
      nn::Graph g(net_.store, params_.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
      const PpoNet::Out o = net_(g, g.constant(obs));
      return std::make_pair(g.value(o.logits), g.value(o.value));
    };
    for (int t = 0; t < H; ++t) {
      const auto [logits, values] = forward();
      const std::vector<float> lp = nn::log_softmax_rows(logits);
      for (int k = 0; k < count; ++k) {
        const int e = first + k;
        const size_t i = static_cast<size_t>(e) * H + t;
        std::copy_n(obs.data() + static_cast<int64_t>(k) * obs_numel_, obs_numel_,
                    obs_.begin() + static_cast<int64_t>(i) * obs_numel_);
        nn::CounterRng rng(act_seed, {static_cast<uint64_t>(iteration_), static_cast<uint64_t>(e),
                                      static_cast<uint64_t>(t)});
        const float* row = lp.data() + static_cast<size_t>(k) * A;
        const int a = sample(row, A, rng.uniform());
        action_[i] = a;
        logp_[i] = row[a];
        value_[i] = values[k];
        PpoEnv& env = *env_[static_cast<size_t>(e)];
        const PpoEnv::Step st = env.step(a);
        reward_[i] = st.reward;
        done_[i] = st.done ? 1 : 0;
        if (st.done) {
          group_ended_[static_cast<size_t>(gi)].push_back(env.episode_return());
          const uint64_t n = episodes_begun_[static_cast<size_t>(e)]++;
          env.reset(nn::hash_u64(ep_seed, nn::hash_u64(static_cast<uint64_t>(e), n)));
        }
      }
    }
    const auto [logits, values] = forward();
    (void)logits;
    for (int k = 0; k < count; ++k) bootstrap_[static_cast<size_t>(first + k)] = values[k];
  });
}

void gae(const float* reward, const float* value, const char* done, int T, float bootstrap,
         float gamma, float lambda, float* adv, float* ret) {
  double next_adv = 0.0, next_value = bootstrap;
  for (int t = T - 1; t >= 0; --t) {
    const double live = done[t] ? 0.0 : 1.0;
    const double delta = reward[t] + gamma * next_value * live - value[t];
    next_adv = delta + static_cast<double>(gamma) * lambda * live * next_adv;
    adv[t] = static_cast<float>(next_adv);
    ret[t] = static_cast<float>(next_adv + value[t]);
    next_value = value[t];
  }
}

void Ppo::advantages() {
  const int H = cfg_.horizon;
  for (int e = 0; e < cfg_.envs; ++e) {
    const size_t i = static_cast<size_t>(e) * H;
    gae(reward_.data() + i, value_.data() + i, done_.data() + i, H,
        bootstrap_[static_cast<size_t>(e)], cfg_.gamma, cfg_.gae_lambda, adv_.data() + i,
        ret_.data() + i);
  }
}

void Ppo::update(PpoIteration& out) {
  const int64_t n = samples_per_iteration();
  const int64_t mb = n / cfg_.minibatches, slice = mb / cfg_.micro_shards;
  const float lr = cfg_.lr * (1.f - static_cast<float>(iteration_) /
                                        static_cast<float>(std::max<int64_t>(1, cfg_.iterations)));
  out.lr = lr;
  std::vector<int64_t> perm(static_cast<size_t>(n));
  constexpr size_t kMetrics = 6;  // loss, policy, value, entropy, approx_kl, clip_fraction
  std::vector<double> sums(kMetrics, 0.0);
  const int S = size_;
  for (int ep = 0; ep < cfg_.epochs; ++ep) {
    for (int64_t i = 0; i < n; ++i) perm[static_cast<size_t>(i)] = i;
    nn::CounterRng rng(nn::hash_u64(cfg_.seed, kShuffleStream),
                       {static_cast<uint64_t>(iteration_), static_cast<uint64_t>(ep)});
    for (int64_t i = n - 1; i > 0; --i)
      std::swap(perm[static_cast<size_t>(i)],
                perm[static_cast<size_t>(rng.uniform_index(static_cast<uint64_t>(i + 1)))]);
    for (int m = 0; m < cfg_.minibatches; ++m) {
      const int64_t* rows = perm.data() + m * mb;
      double mean = 0.0, sq = 0.0;
      for (int64_t k = 0; k < mb; ++k) mean += adv_[static_cast<size_t>(rows[k])];
      mean /= static_cast<double>(mb);
      for (int64_t k = 0; k < mb; ++k) {
        const double d = adv_[static_cast<size_t>(rows[k])] - mean;
        sq += d * d;
      }
      const double inv = 1.0 / (std::sqrt(sq / static_cast<double>(mb)) + 1e-8);
      const float share = 1.f / static_cast<float>(cfg_.micro_shards);
      nn::ShardBuffers& total = nn::run_shards(
          net_.store, cfg_.micro_shards, threads_, kMetrics,
          [&](int shard, nn::ShardBuffers& buf) {
            const int64_t* r = rows + shard * slice;
            nn::Tensor obs = nn::Tensor::empty({static_cast<int>(slice), 3, S, S});
            nn::PpoTargets tg;
            for (int64_t k = 0; k < slice; ++k) {
              const size_t i = static_cast<size_t>(r[k]);
              std::copy_n(obs_.begin() + static_cast<int64_t>(i) * obs_numel_, obs_numel_,
                          obs.data() + k * obs_numel_);
              tg.actions.push_back(action_[i]);
              tg.old_logp.push_back(logp_[i]);
              tg.advantages.push_back(static_cast<float>((adv_[i] - mean) * inv));
              tg.returns.push_back(ret_[i]);
            }
            nn::Graph g(net_.store, params_.data(), buf.grads.data(), nullptr, nullptr,
                        nn::Mode::kTrain);
            const PpoNet::Out o = net_(g, g.constant(obs));
            nn::PpoLossStats st;
            const nn::Var loss = nn::ppo_loss(g, o.logits, o.value, tg, cfg_.loss, &st);
            g.backward(loss, share);
            const double w = share;
            buf.metrics[0] = w * g.value(loss)[0];
            buf.metrics[1] = w * st.policy;
            buf.metrics[2] = w * st.value;
            buf.metrics[3] = w * st.entropy;
            buf.metrics[4] = w * st.approx_kl;
            buf.metrics[5] = w * st.clip_fraction;
          },
          scratch_);
      out.grad_norm = nn::clip_grad_norm(
          total.grads.data(), static_cast<int64_t>(total.grads.size()), cfg_.max_grad_norm);
      adam_.step(params_.data(), total.grads.data(), lr);
      for (size_t k = 0; k < kMetrics; ++k) sums[k] += total.metrics[k];
    }
  }
  const double steps = static_cast<double>(cfg_.epochs) * cfg_.minibatches;
  out.loss = sums[0] / steps;
  out.stats.policy = sums[1] / steps;
  out.stats.value = sums[2] / steps;
  out.stats.entropy = sums[3] / steps;
  out.stats.approx_kl = sums[4] / steps;
  out.stats.clip_fraction = sums[5] / steps;
}

PpoIteration Ppo::iterate() {
  PpoIteration out;
  collect();
  advantages();
  update(out);
  ++iteration_;
  out.iteration = iteration_;
  out.env_steps = iteration_ * samples_per_iteration();
  double sum = 0.0;
  for (const auto& g : group_ended_)
    for (double r : g) {
      sum += r;
      ++out.episodes_ended;
    }
  out.mean_episode_return =
      out.episodes_ended > 0 ? sum / out.episodes_ended : std::numeric_limits<double>::quiet_NaN();
  return out;
}

}  // namespace laof::jobs
