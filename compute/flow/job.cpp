#include "flow/job.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <memory>
#include <stdexcept>

#include "data/dataset.h"
#include "flow/flow_file.h"
#include "flow/job_plan.h"
#include "flow/job_stages.h"
#include "flow/job_writer.h"
#include "flow/opencv_threads.h"

// The job's pieces: job_plan.h (which files and chunks need work; part bookkeeping),
// job_stages.h (the reader, compute and colour threads), job_writer.h (parts and merges),
// work_queue.h and buffer_pool.h (what connects the stages).
namespace laof::flow {
namespace fs = std::filesystem;

std::string part_file_path(const std::string& file, int begin, int end) {
  const fs::path p(file);
  return (p.parent_path() / ".flow-parts" /
          (p.filename().string() + "." + std::to_string(begin) + "-" + std::to_string(end) +
           ".part"))
      .string();
}

std::vector<std::pair<int, int>> chunk_ranges(int trajectories, int chunk) {
  if (chunk < 1) throw std::invalid_argument("chunk_ranges: chunk must be >= 1");
  std::vector<std::pair<int, int>> out;
  for (int b = 0; b < trajectories; b += chunk)
    out.emplace_back(b, std::min(trajectories, b + chunk));
  return out;
}

namespace {

FlowPart compute_part(const SourceInfo& src, int begin, int end, const FlowSettings& s,
                      FlowPipeline& pipeline) {
  FlowPart part;
  part.attributes = detail::part_attributes(s, src);
  part.begin = begin;
  part.end = end;
  const auto trajs = read_for_flow(src.path, src.groups, begin, end, s);
  for (int i = begin; i < end; ++i) {
    const data::Trajectory& tr = trajs[static_cast<size_t>(i - begin)];
    const std::string& g = src.groups[static_cast<size_t>(i)];
    try {
      part.flows.push_back(pipeline.run(tr));
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(src.path + ": group '" + g + "': " + e.what());
    }
    part.groups.push_back(g);
    part.T.push_back(tr.T);
    part.H.push_back(tr.H);
    part.W.push_back(tr.W);
  }
  return part;
}

}  // namespace

std::vector<std::string> dataset_files(const std::string& dir_or_file) {
  std::error_code ec;
  if (fs::is_regular_file(dir_or_file, ec)) return {dir_or_file};
  if (!fs::is_directory(dir_or_file, ec))
    throw std::runtime_error(dir_or_file + ": no such dataset directory or file");
  std::vector<std::string> files;
  const fs::path manifest = fs::path(dir_or_file) / data::kManifestName;
  if (fs::exists(manifest, ec)) {
    // The manifest's order; the files themselves are opened later, one by one, so that a
    // corrupt one is reported without stopping the others. A file split by trajectory is
    // listed twice (train and test groups): it is one file here.
    for (const data::ManifestFile& f : data::read_manifest(manifest.string()).files) {
      const std::string p = (fs::path(dir_or_file) / f.path).string();
      if (std::find(files.begin(), files.end(), p) == files.end()) files.push_back(p);
    }
    return files;
  }
  // No manifest (the paper's files): *.hdf5 / *.h5 in name order, as data::Dataset scans.
  for (const auto& e : fs::directory_iterator(dir_or_file)) {
    const std::string n = e.path().filename().string(), ext = e.path().extension().string();
    if (n.empty() || n[0] == '.' || !e.is_regular_file()) continue;
    if (ext == ".h5" || ext == ".hdf5") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

bool flow_finished(const std::string& file, const FlowSettings& s) {
  return s.recorded_in(inspect_source(file).attributes);
}

FlowPart process_trajectories(const std::string& file, int begin, int end, const FlowSettings& s,
                              FlowPipeline* pipeline) {
  const SourceInfo src = inspect_source(file);
  if (begin < 0 || end < begin || end > static_cast<int>(src.groups.size()))
    throw std::invalid_argument(file + ": trajectories [" + std::to_string(begin) + ", " +
                                std::to_string(end) + ") out of range (file has " +
                                std::to_string(src.groups.size()) + ")");
  std::unique_ptr<FlowPipeline> own;
  if (!pipeline) {
    own = std::make_unique<FlowPipeline>(s);
    pipeline = own.get();
  }
  return compute_part(src, begin, end, s, *pipeline);
}

JobReport run_flow_job(const std::string& dir_or_file, const JobOptions& o) {
  single_threaded_opencv();
  o.settings.validate();
  if (o.threads < 1) throw std::invalid_argument("flow job: threads must be >= 1");
  if (o.chunk < 1) throw std::invalid_argument("flow job: chunk must be >= 1");
  const auto t_start = std::chrono::steady_clock::now();
  JobReport rep;
  const std::vector<std::string> files = dataset_files(dir_or_file);
  rep.files = static_cast<int>(files.size());
  // 1. Plan: which files and chunks need work.
  std::vector<detail::FileWork> work = detail::plan_files(files, o, rep);
  // 2. Run the stages; this thread is the writer (3. merges each file when it is complete).
  detail::JobStages stages(work, o);
  stages.start();
  detail::JobWriter writer(work, o, rep);
  detail::Event ev;
  while (stages.events().pop(ev)) writer.handle(ev);
  stages.join();
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return rep;
}

}  // namespace laof::flow
