#pragma once
// One HDF5 file of trajectories in the paper's layout (trajectory.h): groups demo1..demoN at
// the root, one trajectory each, gzip-compressed chunked datasets.
//
// Reading accepts the paper's files (no extras) and ours. Types: obs / obs_of / obs_sam /
// obs_render / gt_mask must be uint8; ta any integer (read as int64); actions, rewards,
// ep_returns and gt_flow any float (read as float32); mask_nums any integer (int8); done
// h5py's bool (an enum {FALSE = 0, TRUE = 1} over int8) or a 1-byte integer, values 0/1.
// Shapes: obs (T,H,W,3), per-step fields (T,) or (T,1), actions (T,A), gt_mask (T,H,W),
// gt_flow (T,H,W,2), obs_of / obs_sam (T,H,W,3), obs_render (T,R,R,3). Required: obs, done,
// rewards and ta or actions; a missing ep_returns is derived (the sum of rewards on every
// step). Anything else (a missing field, wrong type or shape, an unreadable or truncated file,
// corrupt compressed data) throws std::runtime_error "<file>: group '<g>', field '<f>': why".
//
// Writing (TrajectoryFileWriter, write_trajectory_file): to a temporary file in the target's
// directory, then fsync and rename over the target, so readers see the old file or the whole
// new one, never a part. done is written as h5py's bool enum, ta int64, actions float32,
// rewards / ep_returns float32, mask_nums int8; strings (attributes) as variable-length UTF-8.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "data/trajectory.h"

namespace laof::data {

// Which fields to read (bit mask).
enum Field : unsigned {
  kObs = 1u << 0,
  kActions = 1u << 1,  // ta and / or actions
  kDone = 1u << 2,
  kRewards = 1u << 3,
  kEpReturns = 1u << 4,
  kGtMask = 1u << 5,
  kGtFlow = 1u << 6,
  kObsOf = 1u << 7,
  kObsSam = 1u << 8,
  kMaskNums = 1u << 9,
  kObsRender = 1u << 10,
  kAllFields = (1u << 11) - 1,
  kSmallFields = kActions | kDone | kRewards | kEpReturns | kMaskNums,  // no images
};

struct DatasetInfo {
  std::string name;
  std::vector<int64_t> dims;
  std::string dtype;  // "uint8", "int64", "float32", "enum(int8:FALSE,TRUE)", ...
};

// A trajectory group's shapes, from the metadata only (no data read).
struct GroupInfo {
  std::string name;
  int64_t T = 0;
  int H = 0, W = 0, action_dim = 0;   // action_dim 0: discrete (ta)
  std::vector<DatasetInfo> datasets;  // every dataset of the group, in name order
  Attributes attributes;              // group attributes (instruction, episode, ...)
  bool has(const std::string& field) const;
};

struct FileInfo {
  std::string path;
  Attributes attributes;
  std::vector<GroupInfo> groups;  // demo groups in numeric order
};

// The trajectory groups of a file: names "demo<N>" sorted by N (other groups are ignored).
class TrajectoryFileReader {
 public:
  explicit TrajectoryFileReader(const std::string& path);
  ~TrajectoryFileReader();
  TrajectoryFileReader(TrajectoryFileReader&&) noexcept;
  TrajectoryFileReader& operator=(TrajectoryFileReader&&) noexcept;

  const std::string& path() const;
  const std::vector<std::string>& groups() const;
  Attributes attributes() const;
  // Shapes and types of a group, checked as read() checks them.
  GroupInfo inspect(const std::string& group) const;
  FileInfo inspect_all() const;
  Trajectory read(const std::string& group, unsigned fields = kAllFields) const;
  // Frames [t0, t0 + n) of one uint8 image field ("obs", "obs_of", "obs_sam", "obs_render",
  // "gt_mask") into out, which must hold n frames; reads only the chunks it needs.
  void read_frames(const std::string& group, const std::string& field, int64_t t0, int64_t n,
                   uint8_t* out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

FileInfo inspect_file(const std::string& path);
Trajectory read_trajectory(const std::string& path, const std::string& group,
                           unsigned fields = kAllFields);

struct WriteOptions {
  int gzip_level = 4;   // 0..9
  bool shuffle = true;  // HDF5 shuffle filter before gzip on multi-byte types
};

class TrajectoryFileWriter {
 public:
  // Creates "<dir>/.<name>.tmp.<pid>.<n>" next to `path`.
  explicit TrajectoryFileWriter(std::string path, WriteOptions opts = {});
  // Without commit(), the temporary file is removed and `path` is untouched.
  ~TrajectoryFileWriter();
  TrajectoryFileWriter(const TrajectoryFileWriter&) = delete;
  TrajectoryFileWriter& operator=(const TrajectoryFileWriter&) = delete;

  // Writes a trajectory as the next group demo<count() + 1>; returns the name. validate()s
  // it first (std::invalid_argument); HDF5 failures throw std::runtime_error.
  std::string add(const Trajectory& t);
  // Writes it under an explicit group name (e.g. keeping names when rewriting a file).
  void add(const std::string& group, const Trajectory& t);
  // Writes the file attributes, closes, fsyncs and renames the file to `path`.
  void commit(const Attributes& attrs);

  int count() const { return count_; }
  const std::string& path() const { return path_; }
  const std::string& temp_path() const { return tmp_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_, tmp_;
  WriteOptions opts_;
  int count_ = 0;
  bool committed_ = false;
};

// All of `trajectories` as demo1..demoN plus `attrs`, atomically (TrajectoryFileWriter).
void write_trajectory_file(const std::string& path, const Attributes& attrs,
                           const std::vector<Trajectory>& trajectories, WriteOptions opts = {});

}  // namespace laof::data
