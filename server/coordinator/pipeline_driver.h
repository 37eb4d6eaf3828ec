#pragma once
// Training jobs with stages 2-3 (distill.steps > 0): stage 1 as a TrainingDriver, then, on
// the job's final checkpoint, stages 2-3 as an EvaluationDriver. Both live in the job's
// training.out_dir, which every host sees (the coordinator's --state is private to it): stage
// 1's final.safetensors is copied there (the workers read it) and the evaluation's out_dir is
// out_dir/eval (summary.textproto, policy.safetensors, the decoder's rollouts). The result is
// stage 1's (final parameters, SHA-256; checkpoint: out_dir/final.safetensors) with the
// evaluation's figures added to its details.
// Stage 1's end is journalled as `checkpoint <steps> final.safetensors`, so a restart during
// stages 2-3 does not redo stage 1.
#include <memory>
#include <string>

#include "coordinator/evaluation_driver.h"
#include "coordinator/training_driver.h"

namespace laof::service {

class PipelineDriver : public JobDriver {
 public:
  PipelineDriver(const proto::JobSpec& spec, const std::string& spec_text,
                 const std::string& job_id, const std::string& job_dir, const JournalState& j,
                 Journal& journal);
  TaskKind task_kind() const override { return current().task_kind(); }
  std::string stage() const override { return current().stage(); }
  int64_t total() const override { return stage1_steps_ + distill_steps_ + 1; }
  int64_t progress() const override;
  bool finished() const override { return rest_ && rest_->finished(); }
  bool stepwise() const override { return current().stepwise(); }
  std::vector<int64_t> next_batch() override;
  void dispatch(const std::string& worker, const std::vector<int64_t>& tasks,
                Outbox& out) override {
    current().dispatch(worker, tasks, out);
  }
  int64_t on_chunk(const ChunkView& c) override { return current().on_chunk(c); }
  bool batch_ready() const override { return current().batch_ready(); }
  std::vector<std::string> awaiting_from() const override { return current().awaiting_from(); }
  void batch_done(Outbox& out) override { current().batch_done(out); }
  std::vector<std::string> prepare(const std::vector<std::string>& workers, Outbox& out) override {
    return current().prepare(workers, out);
  }
  bool worker_lost(const std::string& worker) override { return current().worker_lost(worker); }
  void end(Outbox& out) override { current().end(out); }
  JobResultMsg finish() override;
  // Stage 1's details, stages 2-3's in `evaluation`, the distilled policy's SHA-256.
  proto::JobDetails details() const override;
  float loss() const override { return current().loss(); }
  double samples_per_unit() const override { return current().samples_per_unit(); }
  std::string batch_record() const override { return current().batch_record(); }

 private:
  const JobDriver& current() const;
  JobDriver& current();

  proto::JobSpec spec_;
  std::string job_id_, dir_;
  JournalState journal_state_;
  Journal& journal_;
  int64_t stage1_steps_ = 0, distill_steps_ = 0;
  std::unique_ptr<TrainingDriver> stage1_;  // until stage 1 is finished
  JobResultMsg stage1_result_;
  proto::JobDetails stage1_details_;
  std::string policy_sha256_;               // when finished
  std::unique_ptr<EvaluationDriver> rest_;  // then
};

}  // namespace laof::service
