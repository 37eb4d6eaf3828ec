#include "coordinator/task_drivers.h"

#include <cstdio>
#include <filesystem>
#include <memory>

#include "flow/flow_file.h"
#include "flow/job.h"
#include "jobs/job_spec.h"
#include "jobs/task_specs.h"
#include "transport/job_details.h"

namespace laof::service {
namespace fs = std::filesystem;

PhasedDriver::PhasedDriver(std::string job_id, std::string spec_text, std::vector<Phase> phases,
                           const JournalState& j)
    : job_id_(std::move(job_id)), spec_text_(std::move(spec_text)), phases_(std::move(phases)) {
  for (Phase& p : phases_)  // p.done holds what the factory found on disk
    for (int64_t t : p.tasks)
      if (j.tasks_done.count({p.kind, t})) p.done.insert(t);
  for (const Phase& p : phases_) skipped_ += static_cast<int64_t>(p.done.size());
}

TaskKind PhasedDriver::task_kind() const {  // after the last phase: the last phase's
  return phases_[std::min(current_, phases_.size() - 1)].kind;
}
std::string PhasedDriver::stage() const {
  return current_ < phases_.size() ? phases_[current_].label : "done";
}
int64_t PhasedDriver::total() const {
  int64_t n = 0;
  for (const Phase& p : phases_) n += static_cast<int64_t>(p.tasks.size());
  return n;
}
int64_t PhasedDriver::progress() const {
  int64_t n = 0;
  for (const Phase& p : phases_) n += static_cast<int64_t>(p.done.size());
  return n;
}
bool PhasedDriver::finished() const {
  return progress() >= total();
}

std::vector<int64_t> PhasedDriver::next_batch() {
  batch_.clear();
  attempts_.clear();
  for (current_ = 0; current_ < phases_.size(); ++current_) {
    const Phase& p = phases_[current_];
    for (int64_t t : p.tasks)
      if (!p.done.count(t)) batch_.insert(t);
    if (!batch_.empty()) break;
  }
  return {batch_.begin(), batch_.end()};
}

void PhasedDriver::dispatch(const std::string& worker, const std::vector<int64_t>& tasks,
                            Outbox& out) {
  AssignMsg a;
  a.worker_id = worker;
  a.job_id = job_id_;
  a.kind = task_kind();
  a.step = static_cast<int64_t>(current_);
  a.attempt = out.next_attempt();
  a.tasks = tasks;
  a.spec_text = spec_text_;
  attempts_[a.attempt] = worker;
  out.send_assign(worker, a);
  workers_used_.insert(worker);
}

int64_t PhasedDriver::on_chunk(const ChunkView& c) {
  if (c.step != static_cast<int64_t>(current_))
    throw std::runtime_error("result for phase " + std::to_string(c.step) + ", current phase is " +
                             std::to_string(current_));
  if (!attempts_.count(c.attempt))
    throw std::runtime_error("result for unknown attempt " + std::to_string(c.attempt));
  if (!batch_.count(c.task))
    throw std::runtime_error("result for task " + std::to_string(c.task) +
                             " that is not in the current batch");
  if (!c.error.empty()) throw TaskFailed(c.task, c.error);
  if (auto e = validate(c, 0); !e.empty()) throw std::runtime_error(e);
  Phase& p = phases_[current_];
  if (!p.done.insert(c.task).second) return -1;  // duplicate
  // metrics: [0] frames (or episodes' frames), [1] task seconds.
  if (c.metrics.size() >= 2) {
    frames_ += c.metrics[0];
    task_seconds_ += c.metrics[1];
  }
  return c.task;
}

proto::JobDetails PhasedDriver::details() const {
  proto::JobDetails d;
  d.set_tasks(static_cast<int32_t>(total()));
  d.set_skipped(static_cast<int32_t>(skipped_));
  d.set_frames(rounded(frames_, 0));
  d.set_task_seconds(rounded(task_seconds_, 3));
  d.set_wall_seconds(rounded(
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count(), 3));
  // Each phase's task count in the field named by its label.
  const auto* desc = proto::JobDetails::descriptor();
  for (const Phase& p : phases_) {
    const auto* f = desc->FindFieldByName(p.label);
    if (f == nullptr || f->cpp_type() != google::protobuf::FieldDescriptor::CPPTYPE_INT32 ||
        f->is_repeated())
      throw std::logic_error("phase '" + p.label + "' has no task count in JobDetails");
    d.GetReflection()->SetInt32(&d, f, static_cast<int32_t>(p.tasks.size()));
  }
  add_ids(d.mutable_workers(), workers_used_);
  return d;
}

JobResultMsg PhasedDriver::finish() {
  JobResultMsg r;
  r.job_id = job_id_;
  r.state = JobState::kDone;
  r.steps = progress();
  return r;
}

namespace {

class FlowDriver : public PhasedDriver {
 public:
  FlowDriver(std::string id, std::string text, std::vector<Phase> phases, const JournalState& j,
             std::string dir, int files, int finished)
      : PhasedDriver(std::move(id), std::move(text), std::move(phases), j),
        dir_(std::move(dir)),
        files_(files),
        finished_(finished) {}
  JobResultMsg finish() override {
    JobResultMsg r = PhasedDriver::finish();
    r.checkpoint = dir_;
    return r;
  }
  proto::JobDetails details() const override {
    proto::JobDetails d = PhasedDriver::details();
    d.set_files(files_);
    d.set_already_finished(finished_);
    d.set_dataset_dir(dir_);
    return d;
  }

 private:
  std::string dir_;
  int files_, finished_;
};

}  // namespace

std::unique_ptr<JobDriver> make_flow_driver(const proto::JobSpec& spec,
                                            const std::string& spec_text, const std::string& job_id,
                                            const JournalState& j) {
  const proto::FlowJob& fj = spec.flow();
  const flow::FlowSettings s = jobs::flow_settings(fj);
  const int chunk = jobs::flow_chunk(fj);
  const std::vector<std::string> files = flow::dataset_files(fj.dataset_dir());
  PhasedDriver::Phase parts{TaskKind::kFlowPart, "flow", {}, {}},
      merges{TaskKind::kFlowMerge, "merge", {}, {}};
  int finished = 0;
  for (size_t f = 0; f < files.size(); ++f) {
    const flow::SourceInfo src = flow::inspect_source(files[f]);  // throws naming the file
    if (s.recorded_in(src.attributes)) {
      ++finished;
      continue;
    }
    const auto ranges = flow::chunk_ranges(static_cast<int>(src.groups.size()), chunk);
    if (static_cast<int64_t>(ranges.size()) >= jobs::kFlowFileStride)
      throw std::invalid_argument(files[f] + ": too many chunks; raise flow.chunk");
    std::error_code ec;
    for (size_t c = 0; c < ranges.size(); ++c) {
      const int64_t t = static_cast<int64_t>(f) * jobs::kFlowFileStride + static_cast<int64_t>(c);
      parts.tasks.push_back(t);
      // A part on disk (this job before a restart, or a killed `laof flow extract`) is not
      // recomputed here; run_flow_job in the merge checks it and recomputes it if stale.
      if (fs::exists(flow::part_file_path(files[f], ranges[c].first, ranges[c].second), ec))
        parts.done.insert(t);
    }
    merges.tasks.push_back(static_cast<int64_t>(f));
  }
  auto d = std::make_unique<FlowDriver>(job_id, spec_text,
                                        std::vector<PhasedDriver::Phase>{parts, merges}, j,
                                        fj.dataset_dir(), static_cast<int>(files.size()), finished);
  return d;
}

namespace {

class DatasetDriver : public PhasedDriver {
 public:
  DatasetDriver(std::string id, std::string text, std::vector<Phase> phases, const JournalState& j,
                std::string out)
      : PhasedDriver(std::move(id), std::move(text), std::move(phases), j), out_(std::move(out)) {}
  JobResultMsg finish() override {
    JobResultMsg r = PhasedDriver::finish();
    r.checkpoint = out_;
    return r;
  }

 private:
  std::string out_;
};

}  // namespace

std::unique_ptr<JobDriver> make_dataset_driver(const proto::JobSpec& spec,
                                               const std::string& spec_text,
                                               const std::string& job_id, const JournalState& j) {
  const proto::DatasetJob& dj = spec.dataset();
  const envs::GenerateOptions o = jobs::generate_options(dj);
  const bool resumed = j.state == JobState::kRunning || !j.tasks_done.empty();
  if (!resumed) {
    if (jobs::holds_dataset(o.out_dir) && !o.overwrite)
      throw std::runtime_error(o.out_dir + ": already holds a dataset (set dataset.overwrite)");
    std::error_code ec;
    fs::remove_all(fs::path(o.out_dir) / ".dataset-parts", ec);  // leftovers of another job
  }
  PhasedDriver::Phase parts{TaskKind::kDatasetEpisodes, "episodes", {}, {}},
      merge{TaskKind::kDatasetMerge, "merge", {0}, {}};
  for (int64_t t = 0; t < jobs::dataset_tasks(dj); ++t) {
    parts.tasks.push_back(t);
    const auto [b, e] = jobs::dataset_task_episodes(dj, t);
    std::error_code ec;
    if (resumed && fs::exists(jobs::dataset_part_path(o.out_dir, b, e), ec)) parts.done.insert(t);
  }
  auto d = std::make_unique<DatasetDriver>(
      job_id, spec_text, std::vector<PhasedDriver::Phase>{parts, merge}, j, o.out_dir);
  return d;
}

std::unique_ptr<JobDriver> make_features_driver(const proto::JobSpec& spec,
                                                const std::string& spec_text,
                                                const std::string& job_id, const JournalState& j) {
  (void)jobs::features_options(spec.features());
  const std::vector<std::string> files = features::extract_files(spec.features().dataset_dir());
  PhasedDriver::Phase p{TaskKind::kFeaturesFile, "features", {}, {}};
  for (size_t f = 0; f < files.size(); ++f) p.tasks.push_back(static_cast<int64_t>(f));
  return std::make_unique<PhasedDriver>(job_id, spec_text, std::vector<PhasedDriver::Phase>{p}, j);
}

}  // namespace laof::service
