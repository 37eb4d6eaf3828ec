#pragma once
// Flow-extraction, features and dataset-generation jobs (jobs/task_specs.h has the task
// kinds).
// Both run as phases of independent tasks: the parts (flow chunks / episode shards, spread
// over the workers), then the merges (one per dataset file / one for the dataset). A task
// whose completion is in the journal, or whose part file is on disk, is not run again after
// a restart (a part file that turns out stale or corrupt is recomputed by the merge, so the
// result never depends on it). The outputs live in the dataset directory, which coordinator
// and workers share.
#include <chrono>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "coordinator/job_driver.h"
#include "coordinator/journal.h"
#include "laof/job.pb.h"

namespace laof::service {

class PhasedDriver : public JobDriver {
 public:
  struct Phase {
    TaskKind kind;
    std::string label;  // also its field of JobDetails (the task count): flow, episodes, ...
    std::vector<int64_t> tasks;
    std::set<int64_t> done;
  };
  PhasedDriver(std::string job_id, std::string spec_text, std::vector<Phase> phases,
               const JournalState& j);
  TaskKind task_kind() const override;
  std::string stage() const override;
  int64_t total() const override;
  int64_t progress() const override;
  bool finished() const override;
  std::vector<int64_t> next_batch() override;
  void dispatch(const std::string& worker, const std::vector<int64_t>& tasks, Outbox& out) override;
  int64_t on_chunk(const ChunkView& c) override;
  void batch_done(Outbox&) override {}
  JobResultMsg finish() override;
  proto::JobDetails details() const override;

 protected:
  std::string job_id_, spec_text_;
  std::vector<Phase> phases_;
  size_t current_ = 0;  // phase of the current batch
  std::set<int64_t> batch_;
  std::map<int64_t, std::string> attempts_;  // attempt -> worker
  std::set<std::string> workers_used_;
  int64_t skipped_ = 0;  // tasks found done at start (journal or part file)
  double task_seconds_ = 0, frames_ = 0;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
};

// Throws std::invalid_argument / std::runtime_error when the job cannot start (no dataset,
// unknown sigma, out_dir holds a dataset and overwrite is not set ...).
std::unique_ptr<JobDriver> make_flow_driver(const proto::JobSpec& spec,
                                            const std::string& spec_text, const std::string& job_id,
                                            const JournalState& j);
// Features jobs: one features_file task per dataset file (jobs/task_specs.h); throws when the
// dataset cannot be opened.
std::unique_ptr<JobDriver> make_features_driver(const proto::JobSpec& spec,
                                                const std::string& spec_text,
                                                const std::string& job_id, const JournalState& j);
std::unique_ptr<JobDriver> make_dataset_driver(const proto::JobSpec& spec,
                                               const std::string& spec_text,
                                               const std::string& job_id, const JournalState& j);

}  // namespace laof::service
