#pragma once
// The writer of a flow job (job.h, steps 2-3), on the calling thread: collects the stages'
// events (job_stages.h); writes a chunk's part file when the chunk is complete; when all of a
// file's chunks are in, rewrites the file with the outputs (merge) and deletes its parts.
// Parts computed in this run stay in memory for the merge (up to kKeepBytes in all), so they
// are written but not read back; the others are read. A failure fails its file only
// (JobReport::failed); the other files go on.
#include <cstddef>
#include <string>
#include <vector>

#include "flow/job_plan.h"
#include "flow/job_stages.h"

namespace laof::flow::detail {

class JobWriter {
 public:
  // Updates `work` and `rep` (written, trajectories, frames, parts_computed, failed).
  JobWriter(std::vector<FileWork>& work, const JobOptions& o, JobReport& rep)
      : work_(work), o_(o), rep_(rep) {}
  // One event: a trajectory's outputs, a failure, or a file with nothing to compute.
  void handle(Event& ev);

  static constexpr size_t kKeepBytes = size_t{256} << 20;

 private:
  // Stores a trajectory's outputs; commits its chunk when that is complete. True when the
  // whole file is.
  bool add_result(FileWork& f, Event& ev);
  void commit_chunk(FileWork& f, int c);  // writes chunk c's part file; keeps it if it fits
  void merge(FileWork& f);                // rewrites the file with every chunk's outputs
  void fail_file(FileWork& f, const std::string& msg);
  void release(FileWork& f);  // drops the file's outputs held in memory

  std::vector<FileWork>& work_;
  const JobOptions& o_;
  JobReport& rep_;
  size_t kept_bytes_ = 0;
};

}  // namespace laof::flow::detail
