// Files in the paper's own layout, written with the raw HDF5 C API as h5py writes them.
#include <gtest/gtest.h>

#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "data/window_reader.h"
#include "data_test_util.h"
#include "paper_layout_util.h"

namespace laof::data {
namespace {

using test::TempDir;

void paper_file(const std::string& path, const std::vector<int>& groups, bool bool_enum) {
  test::PaperLayout l;
  l.bool_enum = bool_enum;
  test::paper_file(path, groups, l);
}

TEST(PaperLayout, FileFromThePapersPipelineLoads) {
  TempDir tmp;
  paper_file(tmp.file("bigfish.hdf5"), {1, 2, 10}, true);
  const TrajectoryFileReader r(tmp.file("bigfish.hdf5"));
  EXPECT_EQ(r.groups(), (std::vector<std::string>{"demo1", "demo2", "demo10"})) << "numeric order";
  for (int k : {1, 2, 10}) {
    const Trajectory want = test::make_trajectory(k, 5 + k, 64, 64, false, true, 77);
    const Trajectory got = r.read("demo" + std::to_string(k));
    EXPECT_EQ(got.T, 5 + k);
    EXPECT_EQ(got.obs, want.obs);
    EXPECT_EQ(got.ta, want.ta);
    EXPECT_EQ(got.done, want.done);
    EXPECT_EQ(got.rewards, want.rewards);
    EXPECT_EQ(got.ep_returns, want.ep_returns);
    EXPECT_EQ(got.obs_of, want.obs_of);
    EXPECT_EQ(got.obs_sam, want.obs_sam);
    EXPECT_EQ(got.mask_nums, want.mask_nums);
    EXPECT_TRUE(got.gt_mask.empty());
    EXPECT_TRUE(got.gt_flow.empty());
    EXPECT_TRUE(got.instruction.empty());
  }
}

TEST(PaperLayout, DoneAsPlainUint8Loads) {
  TempDir tmp;
  paper_file(tmp.file("u8.hdf5"), {1}, false);
  EXPECT_EQ(read_trajectory(tmp.file("u8.hdf5"), "demo1").done.back(), 1);
}

TEST(PaperLayout, OurFilesUseTheSameTypes) {
  // What h5py expects: done an enum {FALSE, TRUE} over int8 (numpy bool), ta int64, rewards
  // float32, obs uint8 (checked through the raw C API on a file our writer made).
  TempDir tmp;
  write_trajectory_file(tmp.file("ours.hdf5"), {},
                        {test::make_trajectory(1, 4, 8, 8, false, true, 3)});
  hid_t f = H5Fopen(tmp.file("ours.hdf5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  auto type_of = [&](const char* name) {
    hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
    hid_t t = H5Dget_type(d);
    H5Dclose(d);
    return t;
  };
  hid_t done = type_of("demo1/done");
  EXPECT_EQ(H5Tget_class(done), H5T_ENUM);
  EXPECT_EQ(H5Tget_size(done), 1u);
  hid_t base = H5Tget_super(done);
  EXPECT_TRUE(H5Tequal(base, H5T_STD_I8LE) > 0);
  int8_t v = -1;
  EXPECT_GE(H5Tenum_valueof(done, "FALSE", &v), 0);
  EXPECT_EQ(v, 0);
  EXPECT_GE(H5Tenum_valueof(done, "TRUE", &v), 0);
  EXPECT_EQ(v, 1);
  H5Tclose(base);
  H5Tclose(done);
  hid_t ta = type_of("demo1/ta"), rw = type_of("demo1/rewards"), ob = type_of("demo1/obs"),
        mn = type_of("demo1/mask_nums");
  EXPECT_TRUE(H5Tequal(ta, H5T_STD_I64LE) > 0);
  EXPECT_TRUE(H5Tequal(rw, H5T_IEEE_F32LE) > 0);
  EXPECT_TRUE(H5Tequal(ob, H5T_STD_U8LE) > 0);
  EXPECT_TRUE(H5Tequal(mn, H5T_STD_I8LE) > 0);
  for (hid_t t : {ta, rw, ob, mn}) H5Tclose(t);
  // gzip on the image datasets.
  hid_t d = H5Dopen2(f, "demo1/obs", H5P_DEFAULT);
  hid_t dcpl = H5Dget_create_plist(d);
  EXPECT_EQ(H5Pget_layout(dcpl), H5D_CHUNKED);
  bool gzip = false;
  for (int i = 0; i < H5Pget_nfilters(dcpl); ++i) {
    unsigned flags = 0;
    size_t n = 0;
    gzip |= H5Pget_filter2(dcpl, static_cast<unsigned>(i), &flags, &n, nullptr, 0, nullptr,
                           nullptr) == H5Z_FILTER_DEFLATE;
  }
  EXPECT_TRUE(gzip);
  H5Pclose(dcpl);
  H5Dclose(d);
  H5Fclose(f);
}

TEST(PaperLayout, DirectoryWithoutManifestIsScanned) {
  TempDir tmp;
  paper_file(tmp.file("bigfish_train.hdf5"), {1, 2}, true);
  paper_file(tmp.file("bigfish_test.h5"), {1}, true);
  const Dataset ds = Dataset::open(tmp.path().string());
  EXPECT_TRUE(ds.manifest().scanned);
  EXPECT_EQ(ds.trajectories("train").size(), 2u);
  EXPECT_EQ(ds.trajectories("test").size(), 1u);
  EXPECT_EQ(ds.frames("train"), 6 + 7);
  // Training windows with the paper's flow target obs_sam.
  WindowOptions o;
  o.require_flow = true;
  WindowReader r(ds, o);
  const WindowBatch b = r.batch(0, 0, 16);
  ASSERT_TRUE(b.has_flow);
  for (int i = 0; i < b.n; ++i) {
    const size_t fb = 64 * 64 * 3;
    EXPECT_EQ(b.obs1[i * fb + 1], b.obs0[i * fb + 1] + 1) << "o_t+1 follows o_t";
    EXPECT_EQ(b.flow[i * fb + 5], b.obs0[i * fb + 5] ^ 0x5a) << "flow target is obs_sam[t]";
  }
}

}  // namespace
}  // namespace laof::data
