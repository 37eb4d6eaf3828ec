#pragma once
// Helpers for the data tests: temporary directories, synthetic trajectories, raw HDF5 files.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "common/temp_dir.h"
#include "data/trajectory.h"
#include "nn/rng.h"

namespace laof::data::test {

namespace fs = std::filesystem;

using laof::test::TempDir;  // tests/common/temp_dir.h

// A trajectory with every field filled with seeded random values. Frame t of trajectory `id`
// has obs[t](0,0) = {id, t % 256, t / 256} so windows can be traced back.
inline Trajectory make_trajectory(int id, int T, int H, int W, bool continuous, bool extras,
                                  uint64_t seed) {
  nn::CounterRng rng(seed, {static_cast<uint64_t>(id)});
  Trajectory t;
  t.T = T;
  t.H = H;
  t.W = W;
  const size_t hw = static_cast<size_t>(H) * W;
  t.obs.resize(static_cast<size_t>(T) * hw * 3);
  for (auto& v : t.obs) v = static_cast<uint8_t>(rng.next_u32());
  for (int k = 0; k < T; ++k) {
    uint8_t* f = t.obs.data() + static_cast<size_t>(k) * hw * 3;
    f[0] = static_cast<uint8_t>(id);
    f[1] = static_cast<uint8_t>(k % 256);
    f[2] = static_cast<uint8_t>(k / 256);
  }
  if (continuous) {
    t.action_dim = 3;
    t.actions.resize(static_cast<size_t>(T) * 3);
    for (auto& a : t.actions) a = 2 * rng.uniform() - 1;
  } else {
    t.ta.resize(static_cast<size_t>(T));
    for (auto& a : t.ta) a = static_cast<int64_t>(rng.uniform_index(9));
  }
  t.done.assign(static_cast<size_t>(T), 0);
  t.done.back() = 1;
  t.rewards.resize(static_cast<size_t>(T));
  for (auto& r : t.rewards) r = rng.uniform() < 0.1f ? 1.f : 0.f;
  float sum = 0;
  for (float r : t.rewards) sum += r;
  t.ep_returns.assign(static_cast<size_t>(T), sum);
  if (extras) {
    t.gt_mask.resize(static_cast<size_t>(T) * hw);
    for (auto& m : t.gt_mask) m = rng.uniform() < 0.1f;
    t.gt_flow.resize(static_cast<size_t>(T) * hw * 2);
    for (auto& f : t.gt_flow) f = rng.normal();
    t.obs_of.resize(t.obs.size());
    for (auto& v : t.obs_of) v = static_cast<uint8_t>(rng.next_u32());
    t.obs_sam.resize(t.obs.size());
    for (size_t i = 0; i < t.obs_sam.size(); ++i) t.obs_sam[i] = t.obs[i] ^ 0x5a;
    t.mask_nums.resize(static_cast<size_t>(T));
    for (auto& m : t.mask_nums) m = static_cast<int8_t>(rng.uniform_index(4));
    t.instruction = "reach the red circle";
    t.attributes["episode"] = std::to_string(id);
  }
  return t;
}

// Writes a dataset with the raw C API (no laof code), chunked + gzip.
inline void raw_dataset(hid_t loc, const char* name, hid_t ftype, hid_t mtype,
                        std::vector<hsize_t> dims, const void* data, bool gzip = true) {
  hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  if (gzip) {
    std::vector<hsize_t> chunk = dims;
    chunk[0] = std::min<hsize_t>(dims[0], 4);
    H5Pset_chunk(dcpl, static_cast<int>(chunk.size()), chunk.data());
    H5Pset_deflate(dcpl, 4);
  }
  hid_t ds = H5Dcreate2(loc, name, ftype, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  ASSERT_GE(ds, 0) << name;
  ASSERT_GE(H5Dwrite(ds, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), 0) << name;
  H5Dclose(ds);
  H5Pclose(dcpl);
  H5Sclose(space);
}

// h5py's numpy-bool type: enum {FALSE = 0, TRUE = 1} over int8.
inline hid_t h5py_bool() {
  hid_t t = H5Tenum_create(H5T_NATIVE_INT8);
  int8_t f = 0, tr = 1;
  H5Tenum_insert(t, "FALSE", &f);
  H5Tenum_insert(t, "TRUE", &tr);
  return t;
}

}  // namespace laof::data::test
