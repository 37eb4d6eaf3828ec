#pragma once
// The flow job's adapter to dataset files (the only file of laof_flow that uses HDF5).
//
// Reading goes through laof_data (data/trajectory_file.h), which validates every field and
// names file, group and field in its errors. Writing the outputs is done here because the job
// must not re-encode what it does not change: the new file is built by
//   - copying every root object except the trajectory groups with H5Ocopy (compressed chunks
//     are copied as stored, not decoded and re-encoded);
//   - for each trajectory group: a new group with the source group's attributes, every child
//     except obs_of / obs_sam / mask_nums copied with H5Ocopy, and the new obs_of (T,H,W,3)
//     uint8, obs_sam (T,H,W,3) uint8, mask_nums (T,) int8 written with laof_data's layout
//     (chunks of whole frames, about 64 KiB and at most 8 frames; gzip level 4);
//   - the source's root attributes, with `attrs` added or replaced (scalar variable-length
//     UTF-8 strings, as laof_data writes them).
// It is written to "<dir>/.<name>.flow-tmp.<pid>" and moved over the source with
// data::atomic_rename (fsync, rename, fsync of the directory): a reader, or a rerun after a
// kill, sees the old file or the whole new one.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "data/trajectory.h"
#include "flow/pipeline.h"

namespace laof::flow {

struct SourceInfo {
  std::string path;
  std::vector<std::string> groups;  // demo groups in numeric order
  data::Attributes attributes;      // file attributes
  std::string stamp;                // "<size>:<mtime ns>", to tell versions of the file apart
};

// Throws std::runtime_error naming the file when it is not a readable dataset file.
SourceInfo inspect_source(const std::string& path);

// Reads trajectories with the fields the settings need (obs; gt_flow for the oracle; gt_mask
// for mask "gt"; obs_render when the group has it and the settings do not ask for scale 1).
// Keeps the file open between reads. Errors name file, group and field (laof_data).
class FlowSourceReader {
 public:
  FlowSourceReader(const std::string& path, const FlowSettings& s);
  ~FlowSourceReader();
  data::Trajectory read(const std::string& group) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Groups [begin, end) through a FlowSourceReader.
std::vector<data::Trajectory> read_for_flow(const std::string& path,
                                            const std::vector<std::string>& groups, int begin,
                                            int end, const FlowSettings& s);

// Writes the outputs (see above). flow_of(i) gives the outputs of groups[i], called once per
// group in order; T, H, W must match the group's obs.
void write_flow_outputs(const SourceInfo& src,
                        const std::function<const TrajectoryFlow&(size_t)>& flow_of,
                        const data::Attributes& attrs);

}  // namespace laof::flow
