// Corrupt, truncated, mis-shaped and mis-typed files: errors that name the file, the group
// and the field; never a crash or a hang.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <stdexcept>

#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "data_test_util.h"

// Under LeakSanitizer (the asan preset): HDF5 1.10 itself leaks a few bytes on some error
// paths for corrupt metadata (RandomByteFlipsNeverCrash); those are not ours.
extern "C" const char* __lsan_default_suppressions() {
  return "leak:libhdf5\n";
}

namespace laof::data {
namespace {

using test::TempDir;

std::string read_error(const std::string& path, const std::string& group = "demo1") {
  try {
    const TrajectoryFileReader r(path);
    for (const std::string& g : r.groups()) r.read(g);
    r.read(group);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

std::vector<char> bytes_of(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<char>(std::istreambuf_iterator<char>(in), {});
}

void write_bytes(const std::string& path, const std::vector<char>& b, size_t n) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(b.data(), static_cast<std::streamsize>(std::min(n, b.size())));
}

// A file in the paper's layout with one field replaced by `mutate` (written raw).
void file_with(const std::string& path,
               const std::function<void(hid_t g, const Trajectory& t)>& mutate,
               const std::vector<std::string>& skip) {
  const Trajectory t = test::make_trajectory(1, 6, 8, 8, false, false, 3);
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  hid_t g = H5Gcreate2(f, "demo1", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  auto want = [&](const char* n) { return std::find(skip.begin(), skip.end(), n) == skip.end(); };
  if (want("obs"))
    test::raw_dataset(g, "obs", H5T_STD_U8LE, H5T_NATIVE_UINT8, {6, 8, 8, 3}, t.obs.data());
  if (want("ta")) test::raw_dataset(g, "ta", H5T_STD_I64LE, H5T_NATIVE_INT64, {6}, t.ta.data());
  if (want("done")) {
    hid_t b = test::h5py_bool();
    test::raw_dataset(g, "done", b, b, {6}, t.done.data());
    H5Tclose(b);
  }
  if (want("rewards"))
    test::raw_dataset(g, "rewards", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {6}, t.rewards.data());
  mutate(g, t);
  H5Gclose(g);
  H5Fclose(f);
}

struct Case {
  const char* name;
  std::vector<std::string> skip;
  std::function<void(hid_t, const Trajectory&)> mutate;
  std::vector<std::string> must_contain;
};

TEST(Corrupt, MissingMisTypedAndMisShapedFieldsNameFileGroupAndField) {
  TempDir tmp;
  const std::vector<float> f6(6, 0.5f), f7(7, 0.5f);
  const std::vector<uint8_t> two = {0, 1, 2, 0, 0, 1};
  const std::vector<float> obs_f(6 * 8 * 8 * 3, 1.f);
  const std::vector<int32_t> i6(6, 1);
  const std::vector<uint8_t> obs3(6 * 8 * 24, 1);
  const std::vector<float> flow_bad(6 * 8 * 8 * 3, 0.f);
  const std::vector<Case> cases = {
      {"missing_done",
       {"done"},
       [](hid_t, const Trajectory&) {},
       {"group 'demo1'", "field 'done'", "missing"}},
      {"missing_obs", {"obs"}, [](hid_t, const Trajectory&) {}, {"field 'obs'", "missing"}},
      {"missing_actions", {"ta"}, [](hid_t, const Trajectory&) {}, {"field 'ta'", "missing"}},
      {"missing_rewards",
       {"rewards"},
       [](hid_t, const Trajectory&) {},
       {"field 'rewards'", "missing"}},
      {"obs_float",
       {"obs"},
       [&](hid_t g, const Trajectory&) {
         test::raw_dataset(g, "obs", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {6, 8, 8, 3}, obs_f.data());
       },
       {"field 'obs'", "expected uint8", "float32"}},
      {"obs_rank3",
       {"obs"},
       [&](hid_t g, const Trajectory&) {
         test::raw_dataset(g, "obs", H5T_STD_U8LE, H5T_NATIVE_UINT8, {6, 8, 24}, obs3.data());
       },
       {"field 'obs'", "expected shape"}},
      {"rewards_int",
       {"rewards"},
       [&](hid_t g, const Trajectory&) {
         test::raw_dataset(g, "rewards", H5T_STD_I32LE, H5T_NATIVE_INT32, {6}, i6.data());
       },
       {"field 'rewards'", "expected a float type", "int32"}},
      {"rewards_too_long",
       {"rewards"},
       [&](hid_t g, const Trajectory&) {
         test::raw_dataset(g, "rewards", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {7}, f7.data());
       },
       {"field 'rewards'", "expected shape (6,)", "(7,)"}},
      {"ta_float",
       {"ta"},
       [&](hid_t g, const Trajectory&) {
         test::raw_dataset(g, "ta", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {6}, f6.data());
       },
       {"field 'ta'", "expected an integer type"}},
      {"done_float",
       {"done"},
       [&](hid_t g, const Trajectory&) {
         test::raw_dataset(g, "done", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {6}, f6.data());
       },
       {"field 'done'", "expected bool"}},
      {"done_value_2",
       {"done"},
       [&](hid_t g, const Trajectory&) {
         test::raw_dataset(g, "done", H5T_STD_U8LE, H5T_NATIVE_UINT8, {6}, two.data());
       },
       {"field 'done'", "not 0 or 1"}},
      {"gt_flow_3_channels",
       {},
       [&](hid_t g, const Trajectory&) {
         test::raw_dataset(g, "gt_flow", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {6, 8, 8, 3},
                           flow_bad.data());
       },
       {"field 'gt_flow'", "expected shape (6,8,8,2)"}},
      {"obs_sam_wrong_frames",
       {},
       [&](hid_t g, const Trajectory& t) {
         test::raw_dataset(g, "obs_sam", H5T_STD_U8LE, H5T_NATIVE_UINT8, {5, 8, 8, 3},
                           t.obs.data());
       },
       {"field 'obs_sam'", "expected shape"}},
  };
  for (const Case& c : cases) {
    const std::string path = tmp.file(std::string(c.name) + ".hdf5");
    file_with(path, c.mutate, c.skip);
    const std::string err = read_error(path);
    ASSERT_FALSE(err.empty()) << c.name << ": no error";
    if (std::getenv("LAOF_SHOW_ERRORS")) std::printf("%s\n", err.c_str());
    EXPECT_NE(err.find(path), std::string::npos) << c.name << ": " << err;
    for (const std::string& s : c.must_contain)
      EXPECT_NE(err.find(s), std::string::npos) << c.name << ": " << err;
  }
}

class CorruptBytes : public ::testing::Test {
 protected:
  void SetUp() override {
    good_ = tmp_.file("good.hdf5");
    write_trajectory_file(good_, {{"env", "fish"}},
                          {test::make_trajectory(1, 20, 32, 32, false, true, 1),
                           test::make_trajectory(2, 20, 32, 32, false, true, 2)});
    bytes_ = bytes_of(good_);
  }
  TempDir tmp_;
  std::string good_;
  std::vector<char> bytes_;
};

TEST_F(CorruptBytes, GarbageEmptyTruncatedAndMissingFilesNameTheFile) {
  const std::string missing = tmp_.file("nope.hdf5");
  EXPECT_NE(read_error(missing).find(missing), std::string::npos);
  const std::string empty = tmp_.file("empty.hdf5");
  write_bytes(empty, {}, 0);
  EXPECT_NE(read_error(empty).find(empty), std::string::npos);
  const std::string garbage = tmp_.file("garbage.hdf5");
  std::vector<char> g(4096);
  for (size_t i = 0; i < g.size(); ++i) g[i] = static_cast<char>((i * 7919) % 251);
  write_bytes(garbage, g, g.size());
  EXPECT_NE(read_error(garbage).find(garbage), std::string::npos);
  for (double frac : {0.02, 0.1, 0.5, 0.9, 0.999}) {
    const std::string cut = tmp_.file("cut.hdf5");
    write_bytes(cut, bytes_, static_cast<size_t>(frac * static_cast<double>(bytes_.size())));
    const std::string err = read_error(cut);
    EXPECT_FALSE(err.empty()) << "truncated at " << frac;
    if (std::getenv("LAOF_SHOW_ERRORS")) std::printf("%s\n", err.c_str());
    EXPECT_NE(err.find(cut), std::string::npos) << err;
  }
  EXPECT_NE(read_error(good_, "demo7").find("group 'demo7'"), std::string::npos);
  EXPECT_EQ(read_error(good_), "");
}

TEST_F(CorruptBytes, CorruptCompressedChunkNamesTheField) {
  // Find the file offset of obs's first chunk with the C API, then damage it.
  hid_t f = H5Fopen(good_.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  hid_t d = H5Dopen2(f, "demo2/obs", H5P_DEFAULT);
  hsize_t offset[4] = {0, 0, 0, 0};
  unsigned mask = 0;
  haddr_t addr = 0;
  hsize_t size = 0;
  ASSERT_GE(H5Dget_chunk_info_by_coord(d, offset, &mask, &addr, &size), 0);
  H5Dclose(d);
  H5Fclose(f);
  ASSERT_GT(size, 64u);
  std::vector<char> b = bytes_;
  for (hsize_t i = size / 4; i < size / 2; ++i) b[addr + i] = static_cast<char>(b[addr + i] ^ 0x55);
  const std::string bad = tmp_.file("badchunk.hdf5");
  write_bytes(bad, b, b.size());
  const std::string err = read_error(bad, "demo2");
  if (std::getenv("LAOF_SHOW_ERRORS")) std::printf("%s\n", err.c_str());
  EXPECT_NE(err.find(bad), std::string::npos) << err;
  EXPECT_NE(err.find("group 'demo2'"), std::string::npos) << err;
  EXPECT_NE(err.find("field 'obs'"), std::string::npos) << err;
  // demo1 is still readable.
  EXPECT_NO_THROW(TrajectoryFileReader(bad).read("demo1"));
}

TEST_F(CorruptBytes, RandomByteFlipsNeverCrash) {
  // Flip one byte at 300 positions spread over the file (metadata and data): every read
  // either succeeds or throws std::runtime_error naming the file.
  const std::string bad = tmp_.file("flip.hdf5");
  nn::CounterRng rng(99);
  int errors = 0;
  for (int k = 0; k < 300; ++k) {
    std::vector<char> b = bytes_;
    const size_t pos = k < 100 ? static_cast<size_t>(k) * 8 % std::min<size_t>(b.size(), 2048)
                               : rng.uniform_index(b.size());
    b[pos] = static_cast<char>(b[pos] ^ (1 + rng.uniform_index(255)));
    write_bytes(bad, b, b.size());
    try {
      const TrajectoryFileReader r(bad);
      for (const std::string& g : r.groups()) r.read(g);
      (void)r.attributes();
    } catch (const std::runtime_error& e) {
      ++errors;
      ASSERT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
  EXPECT_GT(errors, 10);
  RecordProperty("errors_of_300", errors);
}

TEST(Corrupt, ManifestErrorsNameTheManifestAndMember) {
  TempDir tmp;
  auto write = [&](const std::string& text) { std::ofstream(tmp.file("dataset.json")) << text; };
  auto err = [&]() {
    try {
      Dataset::open(tmp.path().string());
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  write(
      "{\"format\": \"laof-dataset\", \"version\": 1, \"env\": \"fish\", \"seed\": 1, \"files\": "
      "[{\"path\": \"a.hdf5\"}]}");
  EXPECT_NE(err().find("files[0]"), std::string::npos) << err();
  EXPECT_NE(err().find("dataset.json"), std::string::npos);
  write(
      "{\"format\": \"laof-dataset\", \"version\": 1, \"env\": \"fish\", \"seed\": -1, \"files\": "
      "[]}");
  EXPECT_NE(err().find("seed"), std::string::npos) << err();
  write("{\"format\": \"laof-dataset\", \"version\": 1,");
  EXPECT_NE(err().find("line 1"), std::string::npos) << err();
  write(
      "{\"format\": \"laof-dataset\", \"version\": 1, \"env\": \"fish\", \"seed\": 1, \"files\": "
      "[{\"path\": \"../x.hdf5\", \"split\": \"train\", \"trajectories\": []}]}");
  EXPECT_NE(err().find("plain file name"), std::string::npos) << err();
}

}  // namespace
}  // namespace laof::data
