// The worker's rollout tasks: a PPO job's (ppo_rollout, ppo_shard, ppo_eval;
// server/coordinator/ppo_driver.h) and an evaluation job's stage-3 rollout groups
// (evaluate_rollout; server/coordinator/evaluation_driver.h).
#include <chrono>
#include <map>

#include "jobs/action_stage.h"
#include "nn/checkpoint.h"
#include "transport/ppo_inputs.h"
#include "transport/rollout_metrics.h"
#include "transport/task_ids.h"
#include "worker.h"

namespace laof::service {
namespace {
using Clock = std::chrono::steady_clock;
}  // namespace

void Worker::execute_ppo(const AssignMsg& a, std::vector<float>& tensor, double params_transfer_s) {
  CachedRun& c = cached_run(a);
  if (!c.ppo) throw std::invalid_argument(to_string(a.kind) + " task of a job that is not ppo");
  const jobs::PpoModel& m = *c.ppo_model;
  const jobs::PpoConfig& cfg = m.config();
  const auto np = static_cast<uint64_t>(m.net().store.params.total());
  if (a.param_floats != np || tensor.size() != np + a.buffer_floats)
    throw std::runtime_error("ppo tensor of " + std::to_string(tensor.size()) + " floats (" +
                             std::to_string(a.param_floats) + " parameters + " +
                             std::to_string(a.buffer_floats) + " inputs) for a network of " +
                             std::to_string(np) + " parameters");
  const float* params = tensor.data();
  const float* p = params + np;
  const float* end = tensor.data() + tensor.size();
  // Every task's inputs, read in task order before any runs.
  std::map<int64_t, RolloutInput> rollouts;
  std::map<int64_t, jobs::PpoSlice> slices;
  const int slice_n = static_cast<int>(static_cast<int64_t>(cfg.envs) * cfg.horizon /
                                       cfg.minibatches / cfg.micro_shards);
  for (int64_t t : a.tasks) {
    const int k = ppo_task_index(t, a.step);
    if (a.kind == TaskKind::kPpoRollout) {
      RolloutInput in = read_rollout_input(p, end, m);
      if (in.group != k)
        throw std::runtime_error("ppo rollout input for group " + std::to_string(in.group) +
                                 " in task " + std::to_string(t) + " (group " + std::to_string(k) +
                                 ")");
      rollouts.emplace(t, std::move(in));
    } else if (a.kind == TaskKind::kPpoShard) {
      if (k >= cfg.micro_shards)
        throw std::runtime_error("ppo shard task " + std::to_string(t) + ": shard " +
                                 std::to_string(k) + " of " + std::to_string(cfg.micro_shards));
      const int64_t n = jobs::PpoSlice::flat_size(slice_n, m.obs_numel());
      if (end - p < n)
        throw std::runtime_error("ppo shard task " + std::to_string(t) + ": its slice needs " +
                                 std::to_string(n) + " floats, " + std::to_string(end - p) +
                                 " are left");
      slices.emplace(t, jobs::PpoSlice::from_flat(p, slice_n, m.obs_numel(), m.num_actions()));
      p += n;
    }
  }
  if (p != end)
    throw std::runtime_error("ppo tensor: " + std::to_string(end - p) +
                             " floats after the tasks' inputs");
  const float share = 1.f / static_cast<float>(cfg.micro_shards);
  run_tasks(a, opt_.threads, [&](TensorHeader& h) {
    const auto t0 = Clock::now();
    h.params_transfer_s = params_transfer_s;
    if (a.kind == TaskKind::kPpoEval) {
      const jobs::RolloutGroupResult r =
          jobs::ppo_eval_group(*c.ppo, m, params, ppo_task_index(h.task, a.step));
      h.metrics = rollout_group_metrics(r);
      h.compute_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      write_tensor(result_writer_, h, {});
      count_shard(h.compute_ms, 0);
      return;
    }
    if (a.kind == TaskKind::kPpoRollout) {
      const RolloutInput& in = rollouts.at(h.task);
      const jobs::PpoGroupSamples s = m.rollout(params, in.iteration, in.group, in.copies);
      const std::vector<float> flat = s.flat();
      h.metrics = {static_cast<double>(s.ended.size())};
      h.compute_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      write_tensor(result_writer_, h, {{flat.data(), flat.size()}});
      count_shard(h.compute_ms, flat.size() * sizeof(float));
      return;
    }
    thread_local nn::ShardBuffers out;
    out.reset(m.net().store, jobs::PpoModel::kMetrics);
    m.shard_gradient(params, slices.at(h.task), share, out);
    h.metrics = out.metrics;
    h.compute_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    write_tensor(result_writer_, h, {{out.grads.data(), out.grads.size()}});
    count_shard(h.compute_ms, out.grads.size() * sizeof(float));
  });
}

void Worker::execute_rollouts(const AssignMsg& a) {
  CachedRun& c = cached_run(a);
  if (!c.dist) throw std::invalid_argument("evaluate_rollout task of a job that is not evaluation");
  const proto::JobSpec spec = jobs::parse_spec(a.spec_text);
  jobs::TrainingRun& run = *c.run;
  const jobs::TrainingSetup& s = run.setup;
  // The distilled policy (the coordinator's file) and the decoders the evaluate task wrote.
  const jobs::LatentPolicy& policy = c.dist->policy();
  const nn::TrainingState st =
      nn::load_checkpoint(jobs::evaluation_policy_file(spec), policy.store);
  const bool bc = methods::traits(s.model.method).behaviour_cloning;
  const std::string out = spec.evaluation().out_dir();
  run_tasks(a, opt_.threads, [&](TensorHeader& h) {
    const auto t0 = Clock::now();
    const int input = static_cast<int>(h.task / kRolloutStride);
    const int group = static_cast<int>(h.task % kRolloutStride);
    jobs::RolloutGroupResult r;
    if (bc) {
      r = jobs::rollout_group(
          *run.data, s,
          [&](const nn::Tensor& obs, const std::vector<int>& instr) {
            nn::Graph g(policy.store, st.params.data(), nullptr, nullptr, nullptr, nn::Mode::kEval);
            return g.value(policy(g, g.constant(obs), instr));
          },
          group);
    } else {
      jobs::ActionStage act(run.model, run.trainer.params(), run.trainer.buffers(), *run.data, s);
      act.load(jobs::stage3_decoder_file(out, input));
      r = act.rollout_group(policy, st.params, group);
    }
    h.metrics = rollout_group_metrics(r);
    h.compute_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    write_tensor(result_writer_, h, {});
  });
}

}  // namespace laof::service
