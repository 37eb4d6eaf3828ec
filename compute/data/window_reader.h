#pragma once
// Training windows (o_t, o_t+1, a_t, flow target) drawn from a dataset.
//
//   Dataset ds = Dataset::open(dir);
//   WindowReader r(ds, {.split = "train", .shard = s, .num_shards = S, .seed = seed});
//   WindowBatch b = r.batch(step, micro_shard, 128);
//
// Windows. A window is (trajectory, t) with 0 <= t <= T-2 and done[t] == 0, so o_t+1 is
// always the next frame of the same trajectory: a window never crosses a trajectory (or, in
// files that concatenate episodes in one group, an episode) boundary.
//
// Sharding. The split's trajectories (Dataset::trajectories order, or options.subset) are cut
// into num_shards
// contiguous blocks; shard s owns block s, [s*N/S, (s+1)*N/S), and never opens another
// trajectory's data (touched() lists what it read).
//
// Choice. choose(step, stream, n) draws n windows uniformly with replacement over the shard's
// windows with CounterRng(seed, {step, shard, stream}) (compute/nn/rng.h): the same
// (seed, step, shard, stream) gives the same windows on every machine, whatever was read or
// cached before. `stream` is free for the caller, e.g. the micro-shard index.
//
// Memory. Small fields (actions, done) of the shard are read when the reader is made. Images
// come from an LRU cache of whole trajectories (obs + flow target) bounded by cache_bytes;
// a trajectory larger than the budget is read two frames at a time (HDF5 hyperslabs), so
// files larger than memory stream.
//
// Not thread-safe (read / batch mutate the cache); choose() is const and thread-safe. Use one
// reader per thread.
#include <cstdint>
#include <list>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "data/dataset.h"

namespace laof::data {

struct WindowOptions {
  std::string split = "train";  // "" = all files
  int shard = 0, num_shards = 1;
  uint64_t seed = 0;
  // Flow target field: "obs_sam" (object-centric, default), "obs_of" (global), or "" (none).
  std::string flow_field = "obs_sam";
  // Throw when a trajectory lacks the flow field (otherwise its windows have no target and
  // WindowBatch::has_flow is false when any window in it lacks one).
  bool require_flow = false;
  int64_t cache_bytes = 512ll << 20;
  // Only these trajectories (indices into Dataset::trajectories(split), e.g. a labelled
  // subset chosen by trajectory); empty: all of the split. Sharding applies to this list.
  std::vector<size_t> subset;
};

struct Window {
  size_t traj = 0;  // index into WindowReader::trajectories()
  int t = 0;
  friend bool operator==(const Window&, const Window&) = default;
};

struct WindowBatch {
  int n = 0, H = 0, W = 0;
  int action_dim = 0;          // 0: discrete (ta)
  std::vector<uint8_t> obs0;   // n*H*W*3, o_t (NHWC uint8 RGB)
  std::vector<uint8_t> obs1;   // n*H*W*3, o_t+1
  std::vector<int64_t> ta;     // n (discrete)
  std::vector<float> actions;  // n*action_dim (continuous)
  bool has_flow = false;
  std::vector<uint8_t> flow;    // n*H*W*3, flow_field[t] (when has_flow)
  std::vector<Window> windows;  // where each came from
};

// Pixels as networks take them: x = v / 255 - 0.5, NHWC uint8 -> NCHW float.
void to_nchw_float(const uint8_t* nhwc, int n, int H, int W, int C, float* nchw);

class WindowReader {
 public:
  WindowReader(const Dataset& ds, WindowOptions opts);
  ~WindowReader();

  const WindowOptions& options() const { return opts_; }
  // This shard's trajectories, in order.
  const std::vector<TrajectoryRef>& trajectories() const { return trajs_; }
  int64_t num_windows() const { return total_; }
  // The `instruction` attribute of trajectory `traj` (`reach`), "" when it has none.
  const std::string& instruction_of(size_t traj) const { return small_.at(traj).instruction; }
  // The discrete labels ta of trajectory `traj` (every step; empty for continuous actions).
  const std::vector<int64_t>& labels_of(size_t traj) const { return small_.at(traj).ta; }
  // Windows of trajectory `traj` (index into trajectories()).
  int64_t windows_of(size_t traj) const { return prefix_.at(traj + 1) - prefix_.at(traj); }
  int H() const { return H_; }
  int W() const { return W_; }
  int action_dim() const { return action_dim_; }

  // The i-th window of the shard (0 <= i < num_windows()), in trajectory then t order.
  Window window_at(int64_t i) const;
  std::vector<Window> choose(uint64_t step, uint64_t stream, int count) const;
  WindowBatch read(const std::vector<Window>& windows);
  WindowBatch batch(uint64_t step, uint64_t stream, int count) {
    return read(choose(step, stream, count));
  }

  // (file path, group) pairs whose data this reader has read.
  const std::set<std::pair<std::string, std::string>>& touched() const { return touched_; }
  int64_t cache_hits() const { return hits_; }
  int64_t cache_misses() const { return misses_; }
  int64_t cached_bytes() const { return cached_bytes_; }

 private:
  struct Small {
    int T = 0;
    std::vector<int64_t> ta;
    std::vector<float> actions;
    std::vector<int> valid;  // window starts, only when some done[t] = 1 with t < T-1
    bool all_valid = true;
    bool has_flow = false;
    int64_t windows = 0;
    std::string instruction;
  };
  struct Images {
    std::vector<uint8_t> obs, flow;
    int64_t bytes = 0;
  };
  const Images* cached(size_t traj);
  void read_pair(size_t traj, int t, uint8_t* o0, uint8_t* o1, uint8_t* fl);
  class FileCache;

  const Dataset& ds_;
  WindowOptions opts_;
  std::vector<TrajectoryRef> trajs_;
  std::vector<Small> small_;
  std::vector<int64_t> prefix_;  // prefix_[i] = windows before trajectory i
  int64_t total_ = 0;
  int H_ = 0, W_ = 0, action_dim_ = 0;
  std::list<size_t> lru_;  // front = most recent
  std::unordered_map<size_t, std::pair<Images, std::list<size_t>::iterator>> cache_;
  int64_t cached_bytes_ = 0, hits_ = 0, misses_ = 0;
  std::set<std::pair<std::string, std::string>> touched_;
  std::unique_ptr<FileCache> files_;
};

}  // namespace laof::data
