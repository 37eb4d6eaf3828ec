#pragma once
// A "flow part": the flow outputs of trajectories [begin, end) of one dataset file, as one
// self-checking blob. It is what a worker computes (process_trajectories in job.h) and what the
// local job keeps on disk between a chunk and the final merge, so a killed job resumes at
// chunk granularity and parts from different workers merge into the same file.
//
// Byte layout (little-endian, as on every machine this runs on):
//   "LAOFPART" | u32 format (1) | u32 n_attrs | n_attrs x (u32 len, key, u32 len, value)
//   | u32 begin | u32 end | (end - begin) x trajectory
//   | u64 FNV-1a-64 of every byte before it
// trajectory = u32 group-name length, name | u32 T | u32 H | u32 W |
//              obs_of (T*H*W*3 bytes) | obs_sam (T*H*W*3) | mask_nums (T bytes)
// The attributes identify what the part is for: the flow settings (FlowSettings::attributes)
// plus "source" (the dataset file's name) and "source_stamp" (its size and mtime) so a part
// of an older version of the file is never merged.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "data/trajectory.h"
#include "flow/pipeline.h"

namespace laof::flow {

struct FlowPart {
  data::Attributes attributes;
  int begin = 0, end = 0;
  std::vector<std::string> groups;    // end - begin group names (demoK)
  std::vector<int> T, H, W;           // per trajectory
  std::vector<TrajectoryFlow> flows;  // end - begin
};

std::string encode_part(const FlowPart& p);
// Throws std::runtime_error "<name>: flow part ...: why" on a bad magic, checksum, size.
FlowPart decode_part(std::string_view bytes, const std::string& name);

// Files: replaced by io/atomic_file.h's rule (temporary file, fsync, rename, fsync of the
// directory; the directory is created if missing), so neither a killed process nor a power loss
// leaves a partial part under the real name; a part damaged otherwise fails its checksum and is
// recomputed (read_part_file throws, the job treats it as absent).
void write_part_file(const std::string& path, const FlowPart& p);
FlowPart read_part_file(const std::string& path);

}  // namespace laof::flow
