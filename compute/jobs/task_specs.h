#pragma once
// Flow-extraction and dataset-generation jobs as tasks (issue 6): what the coordinator plans
// and what a worker runs for one task. Coordinator and workers must see the same files
// (same host, or the dataset directories on a shared mount under the same absolute path).
//
// Flow job (proto FlowJob -> flow::FlowSettings, compute/flow/job.h):
//   "flow_part"  task index = file * kFlowFileStride + c: process_trajectories of chunk c
//                (chunk_ranges(trajectories of the file, chunk)) of file `file` of
//                dataset_files(dataset_dir), stored as its part file (write_part_file);
//   "flow_merge" task index = file: run_flow_job on that file alone, which reuses every part
//                (the same settings and chunk) and rewrites the file atomically.
//   The result is the one `laof flow extract DIR` gives with the same settings, bit for bit:
//   every trajectory is a pure function of (trajectory, settings) (compute/flow/pipeline.h).
//
// Dataset job (proto DatasetJob -> envs::GenerateOptions, compute/envs/generate.h):
//   "dataset_episodes" task index = s: episodes [s * chunk, (s + 1) * chunk) recorded by
//                record_episode and stored in OUT/.dataset-parts/episodes-<a>-<b>.hdf5;
//   "dataset_merge" task 0: generate_dataset with those episodes (GenerateOptions::recorded),
//                which writes exactly the files `laof dataset generate` writes (episodes are
//                independent: episode i is played with episode_seed(seed, i)); episodes the
//                parts lack (min_return drops more than planned) are played by the merge.
//                The return levels (levels episodes) are measured by the merge task too.
//
// Features job (proto FeaturesJob -> features::ExtractOptions, compute/features/extract.h):
//   "features_file" task index = f: extract_features of file f of extract_files(dataset_dir)
//                alone (one thread), which writes DIR/features/<file>.safetensors atomically
//                and leaves an up-to-date one alone: the files `laof features extract DIR`
//                writes with the same options, bit for bit.
#include <cstdint>
#include <string>
#include <utility>

#include "envs/generate.h"
#include "features/extract.h"
#include "flow/pipeline.h"
#include "laof/job.pb.h"

namespace laof::jobs {

inline constexpr int64_t kFlowFileStride = 1000000;  // chunks per file, at most

// Checks a flow job without touching the dataset (at submission); throws
// std::invalid_argument naming the field.
void check_flow_job(const proto::FlowJob& j);
// The settings, with the defaults of the dataset's task (its manifest env) for mask and sigma
// as `laof flow extract` takes them; throws std::invalid_argument when sigma is unknown.
flow::FlowSettings flow_settings(const proto::FlowJob& j);
int flow_chunk(const proto::FlowJob& j);  // default 16

struct FlowPartTask {
  std::string file;
  int begin = 0, end = 0;
};
// The trajectories of a flow_part task; throws std::invalid_argument if out of range.
FlowPartTask flow_part_task(const proto::FlowJob& j, int64_t index);
std::string flow_merge_file(const proto::FlowJob& j, int64_t index);

// Dataset jobs: the options `laof dataset generate` would use (threads 1); throws
// std::invalid_argument naming the field (checks env, knobs and ranges, no file access).
envs::GenerateOptions generate_options(const proto::DatasetJob& j);
int dataset_chunk(const proto::DatasetJob& j);  // default 8
int64_t dataset_tasks(const proto::DatasetJob& j);
std::pair<int, int> dataset_task_episodes(const proto::DatasetJob& j, int64_t index);
std::string dataset_part_path(const std::string& out_dir, int begin, int end);
// What a part is valid for: every option that changes an episode's recording.
std::string dataset_part_stamp(const envs::GenerateOptions& o);
// Worker: records episodes [begin, end) into their part file (temporary name + rename).
// Returns the frames recorded.
int64_t record_dataset_part(const envs::GenerateOptions& o, int begin, int end);
// Worker: the merge (generate_dataset over the parts, threads), then removes the parts.
envs::GenerateSummary merge_dataset(const proto::DatasetJob& j, int threads);
// Whether out_dir already holds a dataset (dataset.json or train-/test- files).
bool holds_dataset(const std::string& out_dir);

// Features jobs: the options of `laof features extract` (threads 1); throws
// std::invalid_argument naming the field (no file access).
features::ExtractOptions features_options(const proto::FeaturesJob& j);

}  // namespace laof::jobs
