// HDF5 trajectory files with fuzzed structure: the bytes choose which datasets a group has,
// their types (uint8, int8, int64, float32, float64, h5py's bool enum, strings), ranks,
// extents (small ones written, huge ones declared chunked and never written) and contents,
// and the file and group attributes; libhdf5 writes a well-formed file from that, and
// TrajectoryFileReader reads it as read_trajectory_file does. This is what laof's own checks
// (types, shapes, sizes before allocation) see; trajectory_raw.cpp mutates the bytes instead.
#include <hdf5.h>

#include <algorithm>
#include <stdexcept>

#include "fuzz_targets.h"

namespace laof::fuzz {

std::string scratch_path(const char* what);         // checkpoint.cpp
int read_trajectory_file(const std::string& path);  // trajectory_raw.cpp

namespace {

constexpr const char* kFields[] = {"obs",     "ta",         "actions",   "done",
                                   "rewards", "ep_returns", "gt_mask",   "gt_flow",
                                   "obs_of",  "obs_sam",    "mask_nums", "obs_render"};

hid_t pick_type(Bytes& in, hid_t& owned) {
  owned = H5I_INVALID_HID;
  switch (in.take<uint8_t>() % 8) {
    case 0:
      return H5T_NATIVE_UINT8;
    case 1:
      return H5T_NATIVE_INT8;
    case 2:
      return H5T_NATIVE_INT64;
    case 3:
      return H5T_NATIVE_FLOAT;
    case 4:
      return H5T_NATIVE_DOUBLE;
    case 5: {  // h5py's bool, sometimes with a third member or a value out of range
      owned = H5Tenum_create(H5T_NATIVE_INT8);
      int8_t f = 0, t = 1, x = static_cast<int8_t>(in.take<uint8_t>());
      H5Tenum_insert(owned, "FALSE", &f);
      H5Tenum_insert(owned, "TRUE", &t);
      if (in.flag()) H5Tenum_insert(owned, "OTHER", &x);
      return owned;
    }
    case 6:
      owned = H5Tcopy(H5T_C_S1);
      H5Tset_size(owned, 1 + in.upto(15));
      return owned;
    default:
      return H5T_NATIVE_UINT16;
  }
}

void add_attribute(Bytes& in, hid_t loc, int i) {
  const std::string name = i % 3 == 0 ? "instruction" : "a" + std::to_string(i);
  hid_t space = in.flag() ? H5Screate(H5S_SCALAR) : [&] {
    const hsize_t n = 1 + in.upto(3);
    return H5Screate_simple(1, &n, nullptr);
  }();
  if (in.flag()) {
    const std::string v = in.str(64);
    hid_t t = H5Tcopy(H5T_C_S1);
    H5Tset_size(t, H5T_VARIABLE);
    hid_t a = H5Acreate2(loc, name.c_str(), t, space, H5P_DEFAULT, H5P_DEFAULT);
    const char* p = v.c_str();
    std::vector<const char*> ps(4, p);
    if (a >= 0) H5Awrite(a, t, ps.data());
    if (a >= 0) H5Aclose(a);
    H5Tclose(t);
  } else {
    hid_t a = H5Acreate2(loc, name.c_str(), H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT);
    double v[4] = {in.take<double>(), 0, 0, 0};
    if (a >= 0) H5Awrite(a, H5T_NATIVE_DOUBLE, v);
    if (a >= 0) H5Aclose(a);
  }
  H5Sclose(space);
}

void add_dataset(Bytes& in, hid_t group, const char* name, int64_t T, int64_t H, int64_t W) {
  const int rank = 1 + static_cast<int>(in.upto(4));
  hsize_t dims[5];
  const hsize_t natural[5] = {static_cast<hsize_t>(T), static_cast<hsize_t>(H),
                              static_cast<hsize_t>(W), 3, 1};
  const bool huge = in.take<uint8_t>() == 0xff;
  uint64_t n = 1;
  for (int d = 0; d < rank; ++d) {
    // Mostly the shape the reader expects, sometimes off by a little, rarely enormous.
    const uint8_t how = in.take<uint8_t>();
    dims[d] = how < 200 ? natural[d] : how < 250 ? in.upto(5) : (huge ? (1ull << 40) : 1000);
    n = dims[d] == 0 ? 0 : (n > (1ull << 50) / dims[d] ? (1ull << 50) : n * dims[d]);
  }
  hid_t owned = H5I_INVALID_HID;
  const hid_t type = pick_type(in, owned);
  hid_t space = H5Screate_simple(rank, dims, nullptr);
  hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  const bool write = n <= 4096;
  if (!write || in.flag()) {  // chunked (and gzip): how large datasets are stored
    hsize_t chunk[5];
    for (int d = 0; d < rank; ++d) chunk[d] = dims[d] == 0 ? 1 : std::min<hsize_t>(dims[d], 64);
    H5Pset_chunk(dcpl, rank, chunk);
    if (in.flag()) H5Pset_deflate(dcpl, 1);
  }
  hid_t ds = H5Dcreate2(group, name, type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  if (ds >= 0 && write && n > 0) {
    std::vector<uint8_t> buf(static_cast<size_t>(n) * H5Tget_size(type));
    for (uint8_t& b : buf) b = in.take<uint8_t>();
    H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data());
  }
  if (ds >= 0) H5Dclose(ds);
  H5Pclose(dcpl);
  H5Sclose(space);
  if (owned != H5I_INVALID_HID) H5Tclose(owned);
}

}  // namespace

int trajectory(const uint8_t* data, size_t size) {
  static const bool quiet = [] { return H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr) >= 0; }();
  (void)quiet;
  Bytes in(data, size);
  const std::string path = scratch_path("struct.h5");
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (f < 0) throw std::runtime_error("fuzz: cannot create " + path);
  for (int i = 0, n = static_cast<int>(in.upto(2)); i < n; ++i) add_attribute(in, f, i);
  const int groups = 1 + static_cast<int>(in.upto(1));
  for (int g = 0; g < groups; ++g) {
    const std::string name = in.flag() ? "demo" + std::to_string(g + 1) : "demo0" + in.str(4);
    hid_t grp = H5Gcreate2(f, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    if (grp < 0) continue;
    const int64_t T = 1 + static_cast<int64_t>(in.upto(3)), H = 1 + in.upto(3), W = 1 + in.upto(3);
    const uint16_t present = in.take<uint16_t>() | 0x0d;  // obs, done, rewards mostly there
    for (int k = 0; k < 12; ++k)
      if ((present >> k) & 1) add_dataset(in, grp, kFields[k], T, H, W);
    for (int i = 0, n = static_cast<int>(in.upto(2)); i < n; ++i) add_attribute(in, grp, i);
    H5Gclose(grp);
  }
  H5Fclose(f);
  read_trajectory_file(path);
  std::remove(path.c_str());
  return 0;
}

}  // namespace laof::fuzz
