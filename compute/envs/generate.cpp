#include "envs/generate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <vector>

#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "nn/parallel.h"
#include "nn/rng.h"

namespace laof::envs {

namespace fs = std::filesystem;

namespace {
constexpr uint64_t kEpisodeTag = 0x455049534f44ull;  // "EPISOD"
constexpr uint64_t kSplitTag = 0x53504c4954ull;      // "SPLIT"
constexpr const char* kFormatVersion = "1";

std::string file_name(const char* split, int index) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s-%05d.hdf5", split, index);
  return buf;
}
}  // namespace

uint64_t episode_seed(uint64_t seed, int64_t episode) {
  return nn::hash_u64(seed, static_cast<uint64_t>(episode), kEpisodeTag);
}

data::Trajectory record_episode(Env& env, Policy& policy, uint64_t seed, bool store_render) {
  env.reset(seed);
  policy.begin_episode(seed);
  data::Trajectory tr;
  const int S = env.obs_size(), R = env.render_size();
  const bool gt = env.ground_truth();
  const bool discrete = env.action_space().discrete;
  tr.H = tr.W = S;
  tr.action_dim = discrete ? 0 : env.action_space().n;
  const size_t fb = static_cast<size_t>(S) * S * 3, mb = static_cast<size_t>(S) * S;
  const size_t reserve = static_cast<size_t>(std::min(env.knobs().max_steps, 4096));
  tr.obs.reserve(reserve * fb);
  if (gt) {
    tr.gt_mask.reserve(reserve * mb);
    tr.gt_flow.reserve(reserve * mb * 2);
  }
  while (!env.done()) {
    tr.obs.insert(tr.obs.end(), env.obs().begin(), env.obs().end());
    if (gt) tr.gt_mask.insert(tr.gt_mask.end(), env.mask().begin(), env.mask().end());
    if (store_render)
      tr.obs_render.insert(tr.obs_render.end(), env.render_obs().begin(), env.render_obs().end());
    const StepResult r = env.step(policy.act(env));
    if (discrete)
      tr.ta.push_back(r.action.index);
    else
      tr.actions.insert(tr.actions.end(), r.action.values.begin(), r.action.values.end());
    tr.rewards.push_back(r.reward);
    tr.done.push_back(r.done ? 1 : 0);
    if (gt) tr.gt_flow.insert(tr.gt_flow.end(), env.flow().begin(), env.flow().end());
  }
  tr.T = env.t();
  if (gt) std::fill(tr.gt_flow.end() - static_cast<std::ptrdiff_t>(mb * 2), tr.gt_flow.end(), 0.f);
  if (store_render) tr.render_size = R;
  float ret = 0;
  for (float x : tr.rewards) ret += x;
  tr.ep_returns.assign(static_cast<size_t>(tr.T), ret);
  tr.instruction = env.instruction();
  tr.attributes["episode_seed"] = std::to_string(seed);
  tr.attributes["success"] = std::to_string(env.success() ? 1 : 0);
  tr.attributes["render_scale"] = std::to_string(env.knobs().render_scale);
  return tr;
}

data::Trajectory replay_episode(Env& env, const data::Trajectory& rec, bool store_render) {
  const auto it = rec.attributes.find("episode_seed");
  if (it == rec.attributes.end())
    throw std::runtime_error("replay_episode: the trajectory has no episode_seed");
  const uint64_t seed = std::stoull(it->second);
  int t = 0;
  FunctionPolicy replay([&](const Env& e) {
    if (t >= rec.T)
      throw std::runtime_error("replay_episode: the replay runs past the recorded end");
    const int i = t++;
    if (e.action_space().discrete)
      return Action::discrete(static_cast<int>(rec.ta[static_cast<size_t>(i)]));
    const auto A = static_cast<size_t>(rec.action_dim);
    return Action::continuous(
        std::vector<float>(rec.actions.begin() + static_cast<std::ptrdiff_t>(i * A),
                           rec.actions.begin() + static_cast<std::ptrdiff_t>((i + 1) * A)));
  });
  data::Trajectory out = record_episode(env, replay, seed, store_render);
  if (out.T != rec.T)
    throw std::runtime_error("replay_episode: the replay ended after " + std::to_string(out.T) +
                             " steps, the record after " + std::to_string(rec.T));
  if (out.rewards != rec.rewards || out.done != rec.done)
    throw std::runtime_error("replay_episode: the replay's rewards differ from the recorded ones");
  const auto rs = rec.attributes.find("render_scale");
  const bool same_render =
      rs != rec.attributes.end() && rs->second == std::to_string(env.knobs().render_scale);
  if (same_render && out.H == rec.H && out.W == rec.W && !rec.obs.empty() && out.obs != rec.obs)
    throw std::runtime_error("replay_episode: the replayed frames differ from the recorded ones");
  for (const auto& [k, v] : rec.attributes)
    if (k != "render_scale") out.attributes.emplace(k, v);
  return out;
}

GenerateSummary generate_dataset(const GenerateOptions& o,
                                 const std::function<void(const GenerateProgress&)>& progress) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  auto seconds = [&]() { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  if (o.episodes < 1) throw std::invalid_argument("generate: --episodes must be >= 1");
  if (o.out_dir.empty()) throw std::invalid_argument("generate: --out is required");
  if (!(o.test_fraction >= 0 && o.test_fraction < 1))
    throw std::invalid_argument("generate: --test-fraction must be in [0, 1)");
  if (!(o.epsilon >= 0 && o.epsilon <= 1))
    throw std::invalid_argument("generate: --epsilon must be in [0, 1]");
  if (!(o.sticky_p >= 0 && o.sticky_p <= 1))
    throw std::invalid_argument("generate: --sticky-p must be in [0, 1]");
  if (!(o.sticky_mean >= 1 && o.sticky_mean <= 1e6))
    throw std::invalid_argument("generate: --sticky-mean must be in [1, 1e6]");
  if (o.episodes_per_file < 1)
    throw std::invalid_argument("generate: --episodes-per-file must be >= 1");
  if (o.store_render && o.knobs.render_scale <= 1)
    throw std::invalid_argument("generate: --store-render needs render_scale > 1");
  const Knobs knobs = resolve_knobs(o.env, o.knobs);  // throws on bad knobs / task
  const int threads = std::max(1, std::min(o.threads, o.episodes));

  // The output directory.
  std::error_code ec;
  fs::create_directories(o.out_dir, ec);
  if (ec) throw std::runtime_error(o.out_dir + ": cannot create: " + ec.message());
  std::vector<fs::path> old;
  for (const auto& e : fs::directory_iterator(o.out_dir)) {
    const std::string n = e.path().filename().string();
    if (n == data::kManifestName || ((n.rfind("train-", 0) == 0 || n.rfind("test-", 0) == 0) &&
                                     e.path().extension() == ".hdf5"))
      old.push_back(e.path());
  }
  if (!old.empty() && !o.overwrite)
    throw std::runtime_error(o.out_dir + ": already holds a dataset (use --overwrite)");
  std::sort(old.begin(), old.end(), [](const fs::path& a, const fs::path& b) {
    return (a.filename() == data::kManifestName) > (b.filename() == data::kManifestName);
  });
  for (const fs::path& p : old) fs::remove(p);  // the manifest first

  // Which episodes are test episodes.
  int n_test = static_cast<int>(std::lround(o.episodes * o.test_fraction));
  if (o.test_fraction > 0 && n_test == 0 && o.episodes >= 2) n_test = 1;
  n_test = std::min(n_test, o.episodes - 1);
  std::vector<std::pair<uint64_t, int>> order;
  for (int i = 0; i < o.episodes; ++i)
    order.emplace_back(nn::hash_u64(o.seed, static_cast<uint64_t>(i), kSplitTag), i);
  std::sort(order.begin(), order.end());
  std::vector<uint8_t> is_test(static_cast<size_t>(o.episodes), 0);
  for (int k = 0; k < n_test; ++k)
    is_test[static_cast<size_t>(order[static_cast<size_t>(k)].second)] = 1;

  data::Manifest m;
  m.env = o.env;
  m.seed = o.seed;
  m.knobs = knobs_to_map(knobs);
  m.generator = {{"epsilon", std::to_string(o.epsilon)},
                 {"episodes", std::to_string(o.episodes)},
                 {"test_fraction", std::to_string(o.test_fraction)},
                 {"min_return", o.min_return > -1e299 ? std::to_string(o.min_return) : "none"},
                 {"ground_truth", o.ground_truth ? "1" : "0"},
                 {"store_render", o.store_render ? "1" : "0"},
                 {"agent_prompt", task_info(o.env).agent_prompt},
                 {"flow_sigma", std::to_string(task_info(o.env).flow_sigma)},
                 {"policy", "scripted expert, epsilon-random"}};
  if (o.sticky_p > 0) {
    m.generator["policy"] = "scripted expert, epsilon-random, sticky random actions";
    m.generator["sticky_p"] = std::to_string(o.sticky_p);
    m.generator["sticky_mean"] = std::to_string(o.sticky_mean);
  }
  auto file_attrs = [&](const char* split) {
    data::Attributes a{{"env", o.env},
                       {"knobs", knobs_to_json(knobs)},
                       {"seed", std::to_string(o.seed)},
                       {"version", kFormatVersion},
                       {"split", split},
                       {"epsilon", std::to_string(o.epsilon)},
                       {"agent_prompt", task_info(o.env).agent_prompt}};
    if (o.sticky_p > 0) {
      a["sticky_p"] = std::to_string(o.sticky_p);
      a["sticky_mean"] = std::to_string(o.sticky_mean);
    }
    return a;
  };

  // Per-thread environments and policies.
  std::vector<std::unique_ptr<Env>> envs;
  std::vector<ExpertPolicy> policies;
  for (int t = 0; t < threads; ++t) {
    envs.push_back(make_env(o.env, knobs));
    envs.back()->set_ground_truth(o.ground_truth);
    policies.emplace_back(o.epsilon, o.seed, StickyRandom{o.sticky_p, o.sticky_mean});
  }

  struct Open {
    std::unique_ptr<data::TrajectoryFileWriter> w;
    data::ManifestFile f;
    int index = 0;
  };
  Open open[2];  // train, test
  const char* split_name[2] = {"train", "test"};
  data::WriteOptions wo;
  wo.gzip_level = o.gzip_level;
  auto flush = [&](int s) {
    if (!open[s].w) return;
    open[s].w->commit(file_attrs(split_name[s]));
    m.files.push_back(std::move(open[s].f));
    open[s].w.reset();
    open[s].f = {};
    open[s].index++;
  };

  GenerateSummary sum;
  sum.episodes = o.episodes;
  sum.test_episodes = n_test;
  sum.train_episodes = o.episodes - n_test;
  double ret_sum = 0;
  std::vector<data::Trajectory> batch(static_cast<size_t>(threads));
  int accepted = 0;
  int64_t played = 0, last_kept = -1;
  const int64_t max_played = static_cast<int64_t>(o.episodes) * std::max(1, o.max_attempts_factor);
  while (accepted < o.episodes) {
    if (played >= max_played)
      throw std::runtime_error(
          "generate: only " + std::to_string(accepted) + " of " + std::to_string(o.episodes) +
          " episodes reached --min-return after " + std::to_string(played) + " played");
    // Play `threads` candidates in parallel, keep them in candidate order.
    const int n = static_cast<int>(std::min<int64_t>(threads, max_played - played));
    auto work = [&](int k) {
      const int64_t ep = played + k;
      data::Trajectory tr;
      if (!o.recorded || !o.recorded(ep, tr))
        tr = record_episode(*envs[static_cast<size_t>(k)], policies[static_cast<size_t>(k)],
                            episode_seed(o.seed, ep), o.store_render);
      tr.attributes["episode"] = std::to_string(ep);
      batch[static_cast<size_t>(k)] = std::move(tr);
    };
    nn::parallel_for(n, n, work);  // slot k: its own env and policy, one thread each
    for (int k = 0; k < n && accepted < o.episodes; ++k) {
      data::Trajectory& tr = batch[static_cast<size_t>(k)];
      const float ret = tr.ep_returns.empty() ? 0.f : tr.ep_returns[0];
      if (ret < o.min_return) continue;
      const int s = is_test[static_cast<size_t>(accepted)] ? 1 : 0;
      Open& f = open[s];
      if (!f.w) {
        f.f.path = file_name(split_name[s], f.index);
        f.f.split = split_name[s];
        f.w = std::make_unique<data::TrajectoryFileWriter>(
            (fs::path(o.out_dir) / f.f.path).string(), wo);
      }
      data::TrajectoryRef ref;
      ref.group = f.w->add(tr);
      ref.T = tr.T;
      ref.ret = ret;
      ref.episode = played + k;
      f.f.trajectories.push_back(ref);
      ret_sum += ret;
      sum.frames += tr.T;
      tr = {};
      ++accepted;
      last_kept = played + k;
      if (f.w->count() >= o.episodes_per_file) flush(s);
      if (progress) progress({accepted, o.episodes, sum.frames, seconds(), "episodes"});
    }
    played += n;
  }
  sum.played =
      last_kept + 1;  // thread-independent (extra candidates of the last batch are not counted)
  flush(0);
  flush(1);
  for (size_t i = 0; i < m.files.size(); ++i)
    for (data::TrajectoryRef& r : m.files[i].trajectories) r.file = i;
  sum.episode_seconds = seconds();
  sum.files = static_cast<int>(m.files.size());
  sum.mean_return = ret_sum / o.episodes;
  if (o.level_episodes > 0) {
    if (progress) progress({o.episodes, o.episodes, sum.frames, seconds(), "levels"});
    sum.levels = measure_return_levels(o.env, knobs, o.level_episodes, o.seed, threads);
    m.has_return_levels = true;
    m.random_return = sum.levels.random;
    m.expert_return = sum.levels.expert;
    m.return_episodes = sum.levels.episodes;
  }
  data::write_manifest(o.out_dir, m);
  sum.seconds = seconds();
  return sum;
}

}  // namespace laof::envs
