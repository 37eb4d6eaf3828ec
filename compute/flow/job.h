#pragma once
// The flow job over a dataset directory: obs_of, obs_sam and mask_nums for every trajectory.
//
//   run_flow_job(dir, {settings, threads})     what `laof flow extract DIR ...` runs
//   process_trajectories(file, i, j, settings) the unit of work of a worker: trajectories
//                                              [i, j) of one file, as a FlowPart (part.h)
//
// For each dataset file F of DIR (dataset_files):
//   1. F's attributes record exactly these settings (FlowSettings::recorded_in): F is
//      finished and is not touched (not even its mtime) — a rerun changes nothing.
//   2. Its trajectories are cut into chunks of `chunk` groups. A chunk whose part file
//      DIR/.flow-parts/<F>.<i>-<j>.part exists and was made for these settings and this
//      version of F (size, mtime) is reused; the others are computed and each is written as
//      a part file (temporary name + rename) as soon as its last trajectory is done (a file
//      that is a single chunk is kept in memory instead).
//   Threads: one reader (the trajectories to compute, in order, at most threads + 1 in
//   flight; it also segments the masks), `threads` compute threads (one FlowPipeline, hence one
//   estimator instance, each), `colour_threads` turning the estimators' outputs into obs_of /
//   obs_sam (colour_step), and the calling thread writing parts and files; reading, colouring
//   and writing overlap the estimators.
//   3. When every chunk is there, F is rewritten with the outputs (flow_file.h: temporary file,
//      then atomic rename over F) and its parts are deleted.
// A job killed at any moment leaves F either as it was or complete, plus finished part files;
// the rerun resumes from them. Every trajectory is computed single-threaded and independently,
// so the outputs are the same whatever the threads, chunking or workers that computed them
// (bit for bit on the same machine type and OpenCV build).
// Errors: a file that cannot be read (corrupt, truncated, missing fields) is reported with its
// name in JobReport::failed and the job goes on with the other files.
// The pieces: job_plan.h (step 1), job_stages.h (the reader, compute and colour threads),
// job_writer.h (parts and merges, on the calling thread), work_queue.h, buffer_pool.h.
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "flow/part.h"
#include "flow/pipeline.h"

namespace laof::flow {

struct JobOptions {
  FlowSettings settings;
  int threads = 1;          // estimator threads (one FlowPipeline each)
  int colour_threads = -1;  // threads colouring the estimators' outputs (flow -> RGB, mask);
                            // -1: as many as `threads`; 0: the estimator threads colour their
                            // own steps. The result does not depend on it.
  int chunk = 16;           // trajectories per part
  std::function<void(const std::string&)> log;  // progress lines (optional)
};

struct JobReport {
  int files = 0, skipped = 0, written = 0;
  int64_t trajectories = 0;  // computed in this run
  int64_t frames = 0;        // frames of those trajectories
  int64_t parts_computed = 0, parts_reused = 0;
  double seconds = 0;
  std::vector<std::pair<std::string, std::string>> failed;  // (file, message)
};

// The dataset files of a directory: those of its manifest dataset.json in manifest order (each
// once, also when the manifest lists a file's train and test groups separately), or
// without a manifest every *.hdf5 / *.h5 file (not hidden) in name order, as data::Dataset
// scans. The files are not opened here. A path to a single file gives that
// file. Throws std::runtime_error naming the path if it does not exist or the manifest is bad.
std::vector<std::string> dataset_files(const std::string& dir_or_file);

// Whether `file` already holds the outputs for these settings.
bool flow_finished(const std::string& file, const FlowSettings& s);

// The worker's task: the outputs of trajectories [begin, end) of `file` (group order), with
// the part's attributes (settings, source name and stamp). Uses `pipeline` if given (it must
// have been made from the same settings), else makes one.
FlowPart process_trajectories(const std::string& file, int begin, int end, const FlowSettings& s,
                              FlowPipeline* pipeline = nullptr);

JobReport run_flow_job(const std::string& dir_or_file, const JobOptions& o);

// For distributed runs (issue 6): a worker computes process_trajectories(F, i, j) for one of
// chunk_ranges(trajectories in F, chunk) and stores it with
// write_part_file(part_file_path(F, i, j), part) (or sends encode_part(part) to whoever does);
// run_flow_job with the same settings and chunk then reuses every part and only merges.
std::string part_file_path(const std::string& file, int begin, int end);
std::vector<std::pair<int, int>> chunk_ranges(int trajectories, int chunk);

}  // namespace laof::flow
