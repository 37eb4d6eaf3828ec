#pragma once
// Files in the authors' own layout (reference-facts.md), written with the raw HDF5 C API as
// h5py writes them: groups demo<k> with obs (T,S,S,3) uint8, ta int64, done as numpy bool
// (h5py: enum FALSE/TRUE over int8) or uint8, rewards / ep_returns float32, obs_of / obs_sam
// uint8, mask_nums int8, all gzip; no extras, no attributes. Shared by the data and jobs tests.
// GCC 12 at -O3 finds a path through make_trajectory (data_test_util.h) with empty frames
// in the files that use these helpers and reports a null dereference inside vector::resize
// that cannot happen; the warning is off for the rest of each such test file (a push / pop
// would not cover the inlined code).
#pragma GCC diagnostic ignored "-Wnull-dereference"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <string>
#include <vector>

#include "data_test_util.h"

namespace laof::data::test {

struct PaperLayout {
  int size = 64;          // frames S x S
  int num_actions = 9;    // labels in [0, num_actions)
  bool bool_enum = true;  // done as h5py's bool, else uint8
  uint64_t seed = 77;
};

// The trajectory paper_group writes for group k: make_trajectory(k, T, S, S, ...) with, when
// num_actions != 9, the labels ta[i] = (7 i + k) mod num_actions (every id once T >= it).
inline Trajectory paper_trajectory(int k, int T, const PaperLayout& l) {
  Trajectory t = make_trajectory(k, T, l.size, l.size, false, true, l.seed);
  if (l.num_actions != 9)
    for (size_t i = 0; i < t.ta.size(); ++i)
      t.ta[i] = static_cast<int64_t>((7 * i + static_cast<size_t>(k)) %
                                     static_cast<size_t>(l.num_actions));
  return t;
}

inline void paper_group(hid_t file, int k, int T, const PaperLayout& l) {
  const std::string name = "demo" + std::to_string(k);
  hid_t g = H5Gcreate2(file, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(g, 0);
  const Trajectory t = paper_trajectory(k, T, l);
  const auto uT = static_cast<hsize_t>(T), S = static_cast<hsize_t>(l.size);
  raw_dataset(g, "obs", H5T_STD_U8LE, H5T_NATIVE_UINT8, {uT, S, S, 3}, t.obs.data());
  raw_dataset(g, "ta", H5T_STD_I64LE, H5T_NATIVE_INT64, {uT}, t.ta.data());
  if (l.bool_enum) {
    hid_t b = h5py_bool();
    raw_dataset(g, "done", b, b, {uT}, t.done.data());
    H5Tclose(b);
  } else {
    raw_dataset(g, "done", H5T_STD_U8LE, H5T_NATIVE_UINT8, {uT}, t.done.data());
  }
  raw_dataset(g, "rewards", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {uT}, t.rewards.data());
  raw_dataset(g, "ep_returns", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {uT}, t.ep_returns.data());
  raw_dataset(g, "obs_of", H5T_STD_U8LE, H5T_NATIVE_UINT8, {uT, S, S, 3}, t.obs_of.data());
  raw_dataset(g, "obs_sam", H5T_STD_U8LE, H5T_NATIVE_UINT8, {uT, S, S, 3}, t.obs_sam.data());
  raw_dataset(g, "mask_nums", H5T_STD_I8LE, H5T_NATIVE_INT8, {uT}, t.mask_nums.data());
  H5Gclose(g);
}

// Groups demo<k> for k in `groups`, T = T0 + k each.
inline void paper_file(const std::string& path, const std::vector<int>& groups,
                       const PaperLayout& l = {}, int T0 = 5) {
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  for (int k : groups) paper_group(f, k, T0 + k, l);
  H5Fclose(f);
}

}  // namespace laof::data::test
