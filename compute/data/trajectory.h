#pragma once
// The data contract shared by environments, datasets, the flow job and training.
//
// One trajectory = one HDF5 group `demoK` in the paper's layout (reference-facts.md):
//   obs        (T,H,W,3) uint8  RGB frames, HWC
//   ta         (T,)      int64  true discrete action at t            (discrete tasks)
//   actions    (T,A)     float32 true continuous action at t         (continuous tasks)
//   done       (T,)      bool (stored as uint8 / H5T_NATIVE_HBOOL-compatible enum by h5py)
//   rewards    (T,)      float32
//   ep_returns (T,)      float32 raw episode return, same value on every step
//   obs_of     (T,H,W,3) uint8  flow o_t -> o_t+1 as RGB (global)      [after flow extract]
//   obs_sam    (T,H,W,3) uint8  obs_of * agent mask (object-centric)   [after flow extract]
//   mask_nums  (T,)      int8   number of mask components found         [after flow extract]
// extras written by our generator (absent in the paper's files; readers must cope):
//   gt_mask    (T,H,W)   uint8  1 where the agent is at t
//   gt_flow    (T,H,W,2) float32 exact flow (u = dx, v = dy in pixels of the stored size)
//                               from t to t+1; the last step's flow is zero
//   instruction attribute (string) for `reach` trajectories
//   obs_render (T,R,R,3) uint8  the frames at the render size (only with store_render)
//   group attributes (strings): episode, episode_seed, success, render_scale (our generator)
// Flow at index t is the motion o_t -> o_t+1; the last frame of a trajectory has zero flow.
// Index t holds o_t, the action a_t taken in it, the reward r_t and done_t it earned; done is
// 1 on the last step only (terminal or truncated). o_T (after the last action) is not stored.
//
// Reading and writing: trajectory_file.h (one HDF5 file), dataset.h (a directory with a
// manifest), window_reader.h (training windows).
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace laof::data {

// File-level attributes (env name, knobs, seed, version, flow settings ...), as strings.
using Attributes = std::map<std::string, std::string>;

struct Trajectory {
  int T = 0, H = 0, W = 0;
  std::vector<uint8_t> obs;       // T*H*W*3
  std::vector<int64_t> ta;        // T (discrete) or empty
  std::vector<float> actions;     // T*action_dim (continuous) or empty
  int action_dim = 0;             // 0 for discrete tasks
  std::vector<uint8_t> done;      // T, 0/1
  std::vector<float> rewards;     // T
  std::vector<float> ep_returns;  // T
  std::vector<uint8_t> gt_mask;   // T*H*W or empty
  std::vector<float> gt_flow;     // T*H*W*2 or empty
  std::vector<uint8_t> obs_of;    // T*H*W*3 or empty
  std::vector<uint8_t> obs_sam;   // T*H*W*3 or empty
  std::vector<int8_t> mask_nums;  // T or empty
  std::string instruction;        // `reach` only
  // Additions (absent in the paper's files):
  int render_size = 0;              // R when obs_render is present, else 0
  std::vector<uint8_t> obs_render;  // T*R*R*3 or empty
  Attributes attributes;            // other group attributes (episode, episode_seed, ...)

  size_t frame_bytes() const { return static_cast<size_t>(H) * W * 3; }
  bool discrete() const { return action_dim == 0; }
};

// Checks that every present field has the size its shape needs (T, H, W, action_dim), that
// there is at least one kind of action (ta, or actions with action_dim > 0), done is 0/1 and
// T >= 1. Throws std::invalid_argument naming `where` and the field.
void validate(const Trajectory& t, const std::string& where);

}  // namespace laof::data
