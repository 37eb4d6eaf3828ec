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
//     (chunks of whole frames, about 64 KiB and at most 8 frames; gzip level 4). obs_of and
//     obs_sam are compressed here chunk by chunk, outside HDF5's global lock (libdeflate when
//     built with it, else zlib), and stored with H5Dwrite_chunk: the same standard deflate
//     chunks, which every HDF5 reader decodes to the same bytes;
//   - the source's root attributes, with `attrs` added or replaced (scalar variable-length
//     UTF-8 strings, as laof_data writes them).
// It is written to "<dir>/.<name>.flow-tmp.<pid>" and moved over the source with
// io::publish_file (fsync, rename, fsync of the directory): a reader, or a rerun after a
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
// obs_render, the bulk of the data (T*R*R*3 bytes), is read by whole stored chunks
// (H5Dread_chunk) and inflated here, outside HDF5's global lock, with libdeflate when built
// with it (else zlib): the same bytes as laof_data's read, several times faster. Only the
// layout laof_data writes takes this path (uint8, chunks of whole frames, no filter or
// deflate alone); any other layout or a missing or corrupt chunk is read by laof_data.
// `recycled`: a buffer whose storage becomes obs_render (no allocation, page faults or
// zeroing when it already has the size).
class FlowSourceReader {
 public:
  FlowSourceReader(const std::string& path, const FlowSettings& s);
  ~FlowSourceReader();
  data::Trajectory read(const std::string& group, std::vector<uint8_t> recycled = {}) const;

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
