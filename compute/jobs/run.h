#pragma once
// A whole training job in one process (`laof train`): stage 1 with probes every K steps,
// stage 2 (latent policy), stage 3 (action decoder + rollouts), with everything written to
// an output directory:
//   spec.textproto       the resolved spec (every default filled in)
//   metrics.jsonl, events.out.tfevents.*   scalars (io/run_log.h) named like the authors':
//                        wm_loss, vq_loss, fm_loss, vq_perp, grad_norm, lr, action_loss, kl,
//                        loss; probe/acc (or probe/mse), probe/fit_acc, probe/chance;
//                        distill/loss, distill/lr; distill/test_mse, distill/test_mse_ratio
//                        (not bc: every max(1, distill.steps / 20) steps and before the
//                        first, on 256 fixed test windows; latent_policy.h)
//   ckpt-<step>.safetensors  stage-1 checkpoints every checkpoint_every steps and at the end
//   policy.safetensors   the stage-2 policy parameters
//   summary.textproto    proto/laof/run.proto RunSummary
// Method bc (behaviour cloning, latent_policy.h): no stage 1 (no probes, no ckpt-*), stage 2
// trains the policy on true actions, bc_test_score is its held-out accuracy, and stage 3 rolls
// out its own actions (no decoder).
// The same spec and seed give bitwise the same parameters whatever `threads` is.
#include <functional>
#include <string>
#include <vector>

#include "jobs/job_spec.h"
#include "laof/run.pb.h"

namespace laof::jobs {

struct RunOptions {
  std::string out_dir;  // required; created; files in it are replaced
  int threads = 0;      // 0: the spec's threads
  // Progress lines (stage, step, losses, probe); called on the calling thread.
  std::function<void(const std::string&)> progress;
  int64_t progress_every = 50;  // stage-1 / stage-2 steps between progress lines
  // A stage-1 checkpoint of this spec (e.g. a service job's result): stage 1 is not run, its
  // parameters and buffers are loaded from here (the model's slots must match), then the
  // final probe and stages 2 and 3 run as usual.
  std::string stage1_checkpoint;
  // A stage-2 policy checkpoint (policy.safetensors of this spec, e.g. distilled by the
  // service): stage 2 is not trained, its parameters are loaded from here; distill_loss and
  // distill_seconds are then left for whoever trained it to fill in.
  std::string policy_checkpoint;
  // Stage 3 without its rollouts (the service runs them over the pool): each fitted decoder is
  // written to stage3_decoder_file(out_dir, input) and the summary has no rollout yet.
  bool remote_rollouts = false;
};

// Stage 3's rollouts of a setup, in the order run_training_job reports them: input 0 is bc's
// own policy or the decoder fitted on the IDM's latent, input 1 the decoder fitted on pi(o_t).
std::vector<int> stage3_inputs(const TrainingSetup& s);
std::string stage3_decoder_file(const std::string& out_dir, int input);
// The rollout of `input` into the summary, as run_training_job puts it (rollout, or
// rollout_policy_decoder; input 1 alone is also the summary's rollout).
void record_stage3_rollout(proto::RunSummary& sum, const TrainingSetup& s, int input,
                           const proto::RolloutSummary& ro);

// The spec with every default that training_setup() fills in written back.
proto::JobSpec resolved_spec(const proto::JobSpec& spec, const TrainingSetup& s);

proto::RunSummary run_training_job(const proto::JobSpec& spec, const RunOptions& o);

// The latent probe of the current stage-1 parameters on setup.probe.samples test windows
// (or, for synthetic data, on samples of a separate stream).
proto::ProbePoint probe_latent(TrainingRun& run, int64_t step);

}  // namespace laof::jobs
