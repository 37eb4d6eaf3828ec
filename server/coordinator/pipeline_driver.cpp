#include "coordinator/pipeline_driver.h"

#include <google/protobuf/text_format.h>

#include "coordinator/journal.h"
#include "io/atomic_file.h"
#include "io/files.h"

namespace laof::service {

PipelineDriver::PipelineDriver(const proto::JobSpec& spec, const std::string& spec_text,
                               const std::string& job_id, const std::string& job_dir,
                               const JournalState& j, Journal& journal)
    : spec_(spec), job_id_(job_id), dir_(job_dir), journal_state_(j), journal_(journal) {
  stage1_ = std::make_unique<TrainingDriver>(spec, spec_text, job_id, job_dir, j, journal);
  const jobs::TrainingSetup s = jobs::training_setup(spec);
  stage1_steps_ = s.steps;
  distill_steps_ = s.distill.steps;
}

const JobDriver& PipelineDriver::current() const {
  if (rest_) return *rest_;
  return *stage1_;
}
JobDriver& PipelineDriver::current() {
  if (rest_) return *rest_;
  return *stage1_;
}

int64_t PipelineDriver::progress() const {
  return rest_ ? stage1_steps_ + rest_->progress() : stage1_->progress();
}

std::vector<int64_t> PipelineDriver::next_batch() {
  if (!rest_ && stage1_->finished()) {
    stage1_result_ = stage1_->finish();  // writes final.safetensors (state dir: the resume)
    stage1_details_ = stage1_->details();
    if (journal_state_.checkpoint_step < stage1_steps_)
      journal_.append("checkpoint " + std::to_string(stage1_steps_) + " final.safetensors");
    stage1_.reset();  // its run log is closed before stage 2 opens one in the same folder
    // What the workers read and write goes to the job's shared out_dir, not the state dir.
    const std::string out = spec_.training().out_dir();
    if (out.empty()) throw std::invalid_argument("training.out_dir is empty (distill.steps > 0)");
    io::make_dirs(out);
    const std::string shared = out + "/final.safetensors";
    io::write_file_atomic(shared, io::read_file(stage1_result_.checkpoint));
    stage1_result_.checkpoint = shared;
    proto::JobSpec e;
    e.set_name(spec_.name());
    *e.mutable_evaluation()->mutable_training() = spec_.training();
    e.mutable_evaluation()->set_checkpoint(shared);
    e.mutable_evaluation()->set_out_dir(out + "/eval");
    std::string text;
    google::protobuf::TextFormat::PrintToString(e, &text);
    rest_ = std::make_unique<EvaluationDriver>(e, text, job_id_, dir_, journal_state_, journal_);
  }
  return current().next_batch();
}

JobResultMsg PipelineDriver::finish() {
  policy_sha256_ = rest_->finish().params_sha256;
  return stage1_result_;
}

proto::JobDetails PipelineDriver::details() const {
  proto::JobDetails d = stage1_details_;
  *d.mutable_evaluation() = rest_->details();
  d.set_policy_sha256(policy_sha256_);
  return d;
}

}  // namespace laof::service
