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

// An action that travelled as a float: a whole number in [0, actions), else an error naming
// where it was.
int action_of(float a, int actions, const char* where, size_t sample) {
  if (!(a >= 0.f && a < static_cast<float>(actions)) || a != std::floor(a))
    throw std::runtime_error(std::string("ppo ") + where + ": action " + std::to_string(a) +
                             " at sample " + std::to_string(sample) + " is not one of the " +
                             std::to_string(actions) + " actions");
  return static_cast<int>(a);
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
    : direct(methods::traits(cfg.method).behaviour_cloning),
      encoder(store, "policy", 3, cfg.impala_channels, cfg.image_size, cfg.image_size,
              cfg.impala_features),
      head(store, "policy.head", cfg.impala_features, direct ? num_actions : cfg.latent_dim()),
      actor(direct ? nn::Linear() : nn::Linear(store, "ppo.actor", cfg.latent_dim(), num_actions)),
      critic(store, "ppo.critic", cfg.impala_features, 1) {}

PpoNet::Out PpoNet::operator()(nn::Graph& g, nn::Var obs) const {
  const nn::Var h = encoder(g, obs);
  return {direct ? head(g, h) : actor(g, head(g, h)), critic(g, h)};
}

uint64_t ppo_episode_seed(uint64_t seed, int copy, uint64_t episode) {
  return nn::hash_u64(nn::hash_u64(seed, kEpisodeStream),
                      nn::hash_u64(static_cast<uint64_t>(copy), episode));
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

// --- wire forms -------------------------------------------------------------------------

std::vector<float> PpoGroupSamples::flat() const {
  std::vector<float> out;
  const size_t n = static_cast<size_t>(count) * horizon;
  out.reserve(obs.size() + 5 * n + bootstrap.size());
  out.insert(out.end(), obs.begin(), obs.end());
  for (const auto* v : {&logp, &value, &reward}) out.insert(out.end(), v->begin(), v->end());
  for (int a : action) out.push_back(static_cast<float>(a));
  for (char d : done) out.push_back(d ? 1.f : 0.f);
  out.insert(out.end(), bootstrap.begin(), bootstrap.end());
  out.insert(out.end(), ended.begin(), ended.end());
  return out;
}

PpoGroupSamples PpoGroupSamples::from_flat(const std::vector<float>& data, int first, int count,
                                           int horizon, int obs_numel, int actions,
                                           int64_t n_ended) {
  const size_t n = static_cast<size_t>(count) * horizon;
  const int64_t want = flat_size(count, horizon, obs_numel, n_ended);
  if (n_ended < 0 || n_ended > static_cast<int64_t>(n) || static_cast<int64_t>(data.size()) != want)
    throw std::runtime_error("ppo rollout of copies [" + std::to_string(first) + ", " +
                             std::to_string(first + count) + "): " + std::to_string(data.size()) +
                             " floats, expected " + std::to_string(want));
  PpoGroupSamples s;
  s.first = first;
  s.count = count;
  s.horizon = horizon;
  auto at = data.begin();
  auto take = [&](std::vector<float>& v, size_t k) {
    v.assign(at, at + static_cast<std::ptrdiff_t>(k));
    at += static_cast<std::ptrdiff_t>(k);
  };
  take(s.obs, n * obs_numel);
  take(s.logp, n);
  take(s.value, n);
  take(s.reward, n);
  for (size_t i = 0; i < n; ++i, ++at) s.action.push_back(action_of(*at, actions, "rollout", i));
  for (size_t i = 0; i < n; ++i, ++at) {
    if (*at != 0.f && *at != 1.f)
      throw std::runtime_error("ppo rollout: done flag " + std::to_string(*at) + " at sample " +
                               std::to_string(i));
    s.done.push_back(*at == 1.f ? 1 : 0);
  }
  take(s.bootstrap, static_cast<size_t>(count));
  take(s.ended, static_cast<size_t>(n_ended));
  return s;
}

void PpoSlice::append_flat(std::vector<float>& out) const {
  out.insert(out.end(), obs.begin(), obs.end());
  for (int a : action) out.push_back(static_cast<float>(a));
  for (const auto* v : {&old_logp, &advantage, &ret}) out.insert(out.end(), v->begin(), v->end());
}

PpoSlice PpoSlice::from_flat(const float* data, int n, int obs_numel, int actions) {
  PpoSlice s;
  s.n = n;
  const size_t k = static_cast<size_t>(n);
  s.obs.assign(data, data + k * obs_numel);
  const float* p = data + k * obs_numel;
  for (size_t i = 0; i < k; ++i) s.action.push_back(action_of(p[i], actions, "slice", i));
  s.old_logp.assign(p + k, p + 2 * k);
  s.advantage.assign(p + 2 * k, p + 3 * k);
  s.ret.assign(p + 3 * k, p + 4 * k);
  return s;
}

// --- the stateless compute ----------------------------------------------------------------

PpoModel::PpoModel(const methods::ModelConfig& cfg, int num_actions, const PpoConfig& c,
                   PpoEnvFactory make)
    : net_(cfg, num_actions),
      cfg_(c),
      make_(std::move(make)),
      num_actions_(num_actions),
      size_(cfg.image_size),
      obs_numel_(3 * cfg.image_size * cfg.image_size) {}

int PpoModel::group_size(int group) const {
  if (group < 0 || group >= groups())
    throw std::invalid_argument("ppo: rollout group " + std::to_string(group) + " outside [0, " +
                                std::to_string(groups()) + ")");
  return std::min(kRolloutGroup, cfg_.envs - group * kRolloutGroup);
}

nn::Tensor PpoModel::logits(const float* params, const nn::Tensor& obs) const {
  nn::Graph g(net_.store, params, nullptr, nullptr, nullptr, nn::Mode::kEval);
  return g.value(net_(g, g.constant(obs)).logits);
}

PpoGroupSamples PpoModel::rollout(const float* params, int64_t iteration, int group,
                                  const std::vector<PpoCopy>& copies) const {
  const int H = cfg_.horizon, A = num_actions_;
  const int first = group * kRolloutGroup, count = group_size(group);
  if (static_cast<int>(copies.size()) != count)
    throw std::invalid_argument("ppo: rollout group " + std::to_string(group) + " has " +
                                std::to_string(count) + " copies, got " +
                                std::to_string(copies.size()) + " states");
  // The copies as they stand: reset and replayed.
  std::vector<std::unique_ptr<PpoEnv>> env;
  std::vector<uint64_t> episode;
  for (int k = 0; k < count; ++k) {
    const PpoCopy& c = copies[static_cast<size_t>(k)];
    env.push_back(make_());
    env.back()->reset(ppo_episode_seed(cfg_.seed, first + k, c.episode));
    for (size_t j = 0; j < c.actions.size(); ++j) {
      const int a = c.actions[j];
      if (a < 0 || a >= A)
        throw std::invalid_argument("ppo: replayed action " + std::to_string(a) + " of copy " +
                                    std::to_string(first + k) + " outside [0, " +
                                    std::to_string(A) + ")");
      if (env.back()->step(a).done)
        throw std::runtime_error("ppo: replaying copy " + std::to_string(first + k) +
                                 " ended its episode after " + std::to_string(j + 1) + " of " +
                                 std::to_string(c.actions.size()) +
                                 " actions (the environment is not deterministic)");
    }
    episode.push_back(c.episode);
  }
  PpoGroupSamples s;
  s.first = first;
  s.count = count;
  s.horizon = H;
  const size_t n = static_cast<size_t>(count) * H;
  s.obs.resize(n * obs_numel_);
  for (auto* v : {&s.logp, &s.value, &s.reward}) v->resize(n);
  s.action.resize(n);
  s.done.resize(n);
  s.bootstrap.resize(static_cast<size_t>(count));
  nn::Tensor obs = nn::Tensor::empty({count, 3, size_, size_});
  auto forward = [&] {
    for (int k = 0; k < count; ++k)
      env[static_cast<size_t>(k)]->observe(obs.data() + static_cast<int64_t>(k) * obs_numel_);
    nn::Graph g(net_.store, params, nullptr, nullptr, nullptr, nn::Mode::kEval);
    const PpoNet::Out o = net_(g, g.constant(obs));
    return std::make_pair(g.value(o.logits), g.value(o.value));
  };
  const uint64_t act_seed = nn::hash_u64(cfg_.seed, kActStream);
  for (int t = 0; t < H; ++t) {
    const auto [logits, values] = forward();
    const std::vector<float> lp = nn::log_softmax_rows(logits);
    for (int k = 0; k < count; ++k) {
      const int e = first + k;
      const size_t i = static_cast<size_t>(k) * H + t;
      std::copy_n(obs.data() + static_cast<int64_t>(k) * obs_numel_, obs_numel_,
                  s.obs.begin() + static_cast<int64_t>(i) * obs_numel_);
      nn::CounterRng rng(act_seed, {static_cast<uint64_t>(iteration), static_cast<uint64_t>(e),
                                    static_cast<uint64_t>(t)});
      const float* row = lp.data() + static_cast<size_t>(k) * A;
      const int a = sample(row, A, rng.uniform());
      s.action[i] = a;
      s.logp[i] = row[a];
      s.value[i] = values[k];
      PpoEnv& en = *env[static_cast<size_t>(k)];
      const PpoEnv::Step st = en.step(a);
      s.reward[i] = st.reward;
      s.done[i] = st.done ? 1 : 0;
      if (st.done) {
        s.ended.push_back(static_cast<float>(en.episode_return()));
        en.reset(ppo_episode_seed(cfg_.seed, e, ++episode[static_cast<size_t>(k)]));
      }
    }
  }
  const auto [logits, values] = forward();
  (void)logits;
  for (int k = 0; k < count; ++k) s.bootstrap[static_cast<size_t>(k)] = values[k];
  return s;
}

void PpoModel::shard_gradient(const float* params, const PpoSlice& slice, float share,
                              nn::ShardBuffers& out) const {
  if (slice.n <= 0 || slice.obs.size() != static_cast<size_t>(slice.n) * obs_numel_ ||
      slice.action.size() != static_cast<size_t>(slice.n))
    throw std::invalid_argument("ppo: a slice of " + std::to_string(slice.n) + " samples with " +
                                std::to_string(slice.obs.size()) + " observation floats");
  nn::Tensor obs = nn::Tensor::empty({slice.n, 3, size_, size_});
  std::copy(slice.obs.begin(), slice.obs.end(), obs.data());
  nn::PpoTargets tg;
  tg.actions = slice.action;
  tg.old_logp = slice.old_logp;
  tg.advantages = slice.advantage;
  tg.returns = slice.ret;
  nn::Graph g(net_.store, params, out.grads.data(), nullptr, nullptr, nn::Mode::kTrain);
  const PpoNet::Out o = net_(g, g.constant(obs));
  nn::PpoLossStats st;
  const nn::Var loss = nn::ppo_loss(g, o.logits, o.value, tg, cfg_.loss, &st);
  g.backward(loss, share);
  const double w = share;
  out.metrics[0] = w * g.value(loss)[0];
  out.metrics[1] = w * st.policy;
  out.metrics[2] = w * st.value;
  out.metrics[3] = w * st.entropy;
  out.metrics[4] = w * st.approx_kl;
  out.metrics[5] = w * st.clip_fraction;
}

// --- the learner ----------------------------------------------------------------------------

Ppo::Ppo(const methods::ModelConfig& cfg, int num_actions, const PpoConfig& c, PpoEnvFactory make,
         int threads)
    : model_(cfg, num_actions, c, std::move(make)), cfg_(c), threads_(std::max(1, threads)) {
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
  const PpoNet& net = model_.net();
  params_ = net.store.init_params(nn::hash_u64(c.seed, kInitStream));
  const nn::Linear& last = net.direct ? net.head : net.actor;  // the layer that gives the logits
  const nn::Slot& w = net.store.params.slot(last.w);
  for (int64_t i = 0; i < w.size; ++i) params_[static_cast<size_t>(w.offset + i)] *= 0.01f;
  const nn::Slot& b = net.store.params.slot(last.b);
  std::fill_n(params_.begin() + b.offset, b.size, 0.f);
  adam_ = nn::AdamW(net.store.params.total(), nn::AdamWConfig{0.9f, 0.999f, 1e-5f, 0.f});
  copy_.assign(static_cast<size_t>(c.envs), PpoCopy{});
  obs_.resize(static_cast<size_t>(n) * model_.obs_numel());
  for (auto* v : {&logp_, &value_, &reward_, &adv_, &ret_}) v->resize(static_cast<size_t>(n));
  action_.resize(static_cast<size_t>(n));
  done_.resize(static_cast<size_t>(n));
  bootstrap_.resize(static_cast<size_t>(c.envs));
  group_ended_.assign(static_cast<size_t>(model_.groups()), {});
  accepted_.assign(static_cast<size_t>(model_.groups()), false);
}

int Ppo::load_by_name(const nn::ParamStore& from, const std::vector<float>& params) {
  if (static_cast<int64_t>(params.size()) != from.params.total())
    throw std::invalid_argument("ppo: " + std::to_string(params.size()) +
                                " parameters for a layout of " +
                                std::to_string(from.params.total()));
  const nn::ParamStore& to = model_.net().store;
  int copied = 0;
  for (const nn::Slot& s : from.params.slots()) {
    const int id = to.params.find(s.name);
    if (id < 0) continue;
    const nn::Slot& t = to.params.slot(id);
    if (t.size != s.size)
      throw std::invalid_argument("ppo: slot " + s.name + " has " + std::to_string(s.size) +
                                  " values in the checkpoint, " + std::to_string(t.size) +
                                  " in the network (another model size?)");
    std::copy_n(params.begin() + s.offset, s.size, params_.begin() + t.offset);
    ++copied;
  }
  return copied;
}

void Ppo::restore(std::vector<float> params, nn::AdamW adam, std::vector<PpoCopy> copies,
                  int64_t iterations_done) {
  for (bool a : accepted_)
    if (a || update_ != 0) throw std::logic_error("ppo: restore inside an iteration");
  if (params.size() != params_.size() || adam.m().size() != params_.size() ||
      adam.v().size() != params_.size())
    throw std::invalid_argument("ppo: a state of " + std::to_string(params.size()) +
                                " parameters for a network of " + std::to_string(params_.size()));
  if (copies.size() != copy_.size())
    throw std::invalid_argument("ppo: a state of " + std::to_string(copies.size()) +
                                " environment copies, the job has " + std::to_string(copy_.size()));
  if (iterations_done < 0 || iterations_done > cfg_.iterations)
    throw std::invalid_argument("ppo: a state after " + std::to_string(iterations_done) +
                                " iterations of " + std::to_string(cfg_.iterations));
  params_ = std::move(params);
  adam_ = std::move(adam);
  copy_ = std::move(copies);
  iteration_ = iterations_done;
}

std::vector<PpoCopy> Ppo::copies(int group) const {
  const int first = group * kRolloutGroup, count = model_.group_size(group);
  return {copy_.begin() + first, copy_.begin() + first + count};
}

void Ppo::accept(int group, PpoGroupSamples s) {
  const int first = group * kRolloutGroup, count = model_.group_size(group), H = cfg_.horizon;
  const int obs_numel = model_.obs_numel();
  if (s.first != first || s.count != count || s.horizon != H ||
      s.obs.size() != static_cast<size_t>(count) * H * obs_numel ||
      s.action.size() != static_cast<size_t>(count) * H ||
      s.bootstrap.size() != static_cast<size_t>(count))
    throw std::runtime_error(
        "ppo: samples of copies [" + std::to_string(s.first) + ", +" + std::to_string(s.count) +
        ") x " + std::to_string(s.horizon) + " for group " + std::to_string(group) + " (copies [" +
        std::to_string(first) + ", +" + std::to_string(count) + ") x " + std::to_string(H) + ")");
  if (update_ != 0) throw std::logic_error("ppo: samples accepted during an update");
  const size_t at = static_cast<size_t>(first) * H, n = static_cast<size_t>(count) * H;
  std::copy(s.obs.begin(), s.obs.end(), obs_.begin() + static_cast<int64_t>(at) * obs_numel);
  std::copy_n(s.logp.begin(), n, logp_.begin() + at);
  std::copy_n(s.value.begin(), n, value_.begin() + at);
  std::copy_n(s.reward.begin(), n, reward_.begin() + at);
  std::copy_n(s.action.begin(), n, action_.begin() + at);
  std::copy_n(s.done.begin(), n, done_.begin() + at);
  std::copy_n(s.bootstrap.begin(), count, bootstrap_.begin() + first);
  group_ended_[static_cast<size_t>(group)] = std::move(s.ended);
  accepted_[static_cast<size_t>(group)] = true;
}

void Ppo::begin_update() {
  for (bool a : accepted_)
    if (!a) throw std::logic_error("ppo: update before every rollout group was accepted");
  const int H = cfg_.horizon;
  for (int e = 0; e < cfg_.envs; ++e) {
    const size_t i = static_cast<size_t>(e) * H;
    gae(reward_.data() + i, value_.data() + i, done_.data() + i, H,
        bootstrap_[static_cast<size_t>(e)], cfg_.gamma, cfg_.gae_lambda, adv_.data() + i,
        ret_.data() + i);
    // Where the copy stands after these steps.
    PpoCopy& c = copy_[static_cast<size_t>(e)];
    for (int t = 0; t < H; ++t) {
      if (done_[i + static_cast<size_t>(t)]) {
        ++c.episode;
        c.actions.clear();
      } else {
        c.actions.push_back(action_[i + static_cast<size_t>(t)]);
      }
    }
  }
  update_ = 0;
  sums_.assign(PpoModel::kMetrics, 0.0);
}

std::vector<PpoSlice> Ppo::slices() const {
  if (update_ >= updates()) throw std::logic_error("ppo: every update of the iteration is done");
  const int64_t n = samples_per_iteration();
  const int64_t mb = n / cfg_.minibatches, slice = mb / cfg_.micro_shards;
  const int epoch = update_ / cfg_.minibatches, m = update_ % cfg_.minibatches;
  const int obs_numel = model_.obs_numel();
  // This epoch's permutation (the same for each of its minibatches).
  std::vector<int64_t> perm(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) perm[static_cast<size_t>(i)] = i;
  nn::CounterRng rng(nn::hash_u64(cfg_.seed, kShuffleStream),
                     {static_cast<uint64_t>(iteration_), static_cast<uint64_t>(epoch)});
  for (int64_t i = n - 1; i > 0; --i)
    std::swap(perm[static_cast<size_t>(i)],
              perm[static_cast<size_t>(rng.uniform_index(static_cast<uint64_t>(i + 1)))]);
  const int64_t* rows = perm.data() + m * mb;
  double mean = 0.0, sq = 0.0;
  for (int64_t k = 0; k < mb; ++k) mean += adv_[static_cast<size_t>(rows[k])];
  mean /= static_cast<double>(mb);
  for (int64_t k = 0; k < mb; ++k) {
    const double d = adv_[static_cast<size_t>(rows[k])] - mean;
    sq += d * d;
  }
  const double inv = 1.0 / (std::sqrt(sq / static_cast<double>(mb)) + 1e-8);
  std::vector<PpoSlice> out(static_cast<size_t>(cfg_.micro_shards));
  for (int sh = 0; sh < cfg_.micro_shards; ++sh) {
    PpoSlice& s = out[static_cast<size_t>(sh)];
    s.n = static_cast<int>(slice);
    s.obs.resize(static_cast<size_t>(slice) * obs_numel);
    const int64_t* r = rows + sh * slice;
    for (int64_t k = 0; k < slice; ++k) {
      const size_t i = static_cast<size_t>(r[k]);
      std::copy_n(obs_.begin() + static_cast<int64_t>(i) * obs_numel, obs_numel,
                  s.obs.begin() + k * obs_numel);
      s.action.push_back(action_[i]);
      s.old_logp.push_back(logp_[i]);
      s.advantage.push_back(static_cast<float>((adv_[i] - mean) * inv));
      s.ret.push_back(ret_[i]);
    }
  }
  return out;
}

void Ppo::apply(nn::ShardBuffers& total) {
  if (update_ >= updates()) throw std::logic_error("ppo: every update of the iteration is done");
  if (total.grads.size() != params_.size() || total.metrics.size() < PpoModel::kMetrics)
    throw std::runtime_error("ppo: a gradient of " + std::to_string(total.grads.size()) +
                             " floats for " + std::to_string(params_.size()) + " parameters");
  const float lr = cfg_.lr * (1.f - static_cast<float>(iteration_) /
                                        static_cast<float>(std::max<int64_t>(1, cfg_.iterations)));
  grad_norm_ = nn::clip_grad_norm(total.grads.data(), static_cast<int64_t>(total.grads.size()),
                                  cfg_.max_grad_norm);
  adam_.step(params_.data(), total.grads.data(), lr);
  for (size_t k = 0; k < PpoModel::kMetrics; ++k) sums_[k] += total.metrics[k];
  ++update_;
}

PpoIteration Ppo::end_iteration() {
  if (update_ != updates()) throw std::logic_error("ppo: iteration ended before its updates");
  PpoIteration out;
  out.lr = cfg_.lr * (1.f - static_cast<float>(iteration_) /
                                static_cast<float>(std::max<int64_t>(1, cfg_.iterations)));
  out.grad_norm = grad_norm_;
  const double steps = static_cast<double>(updates());
  out.loss = sums_[0] / steps;
  out.stats.policy = sums_[1] / steps;
  out.stats.value = sums_[2] / steps;
  out.stats.entropy = sums_[3] / steps;
  out.stats.approx_kl = sums_[4] / steps;
  out.stats.clip_fraction = sums_[5] / steps;
  ++iteration_;
  out.iteration = iteration_;
  out.env_steps = iteration_ * samples_per_iteration();
  double sum = 0.0;
  for (auto& g : group_ended_) {
    for (float r : g) {
      sum += r;
      ++out.episodes_ended;
    }
    g.clear();
  }
  out.mean_episode_return =
      out.episodes_ended > 0 ? sum / out.episodes_ended : std::numeric_limits<double>::quiet_NaN();
  accepted_.assign(accepted_.size(), false);
  update_ = 0;
  return out;
}

PpoIteration Ppo::iterate() {
  const int groups = model_.groups();
  std::vector<PpoGroupSamples> got(static_cast<size_t>(groups));
  nn::parallel_for(groups, threads_, [&](int g) {
    got[static_cast<size_t>(g)] = model_.rollout(params_.data(), iteration_, g, copies(g));
  });
  for (int g = 0; g < groups; ++g) accept(g, std::move(got[static_cast<size_t>(g)]));
  begin_update();
  const float share = 1.f / static_cast<float>(cfg_.micro_shards);
  while (update_ < updates()) {
    const std::vector<PpoSlice> sl = slices();
    nn::ShardBuffers& total = nn::run_shards(
        model_.net().store, cfg_.micro_shards, threads_, PpoModel::kMetrics,
        [&](int shard, nn::ShardBuffers& buf) {
          model_.shard_gradient(params_.data(), sl[static_cast<size_t>(shard)], share, buf);
        },
        scratch_);
    apply(total);
  }
  return end_iteration();
}

}  // namespace laof::jobs
