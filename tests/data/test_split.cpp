// Splitting a dataset without a test split by whole trajectories (split_by_trajectory), the
// manifest's rules for a file listed in both splits, and the discrete action count.
#include <gtest/gtest.h>

#include <set>

#include "data/action_count.h"
#include "data/dataset.h"
#include "data/window_reader.h"
#include "paper_layout_util.h"  // and data_test_util.h

namespace laof::data {
namespace {

using test::TempDir;

// Files a (5 groups), b (1 group), c (4 groups), all "train".
Manifest three_files() {
  Manifest m;
  m.env = "bigfish";
  const std::vector<std::pair<std::string, int>> files = {
      {"a.hdf5", 5}, {"b.hdf5", 1}, {"c.hdf5", 4}};
  for (const auto& [path, n] : files) {
    ManifestFile f;
    f.path = path;
    f.split = "train";
    for (int k = 1; k <= n; ++k) {
      TrajectoryRef t;
      t.file = m.files.size();
      t.group = "demo" + std::to_string(k);
      t.T = 10 + k;
      f.trajectories.push_back(t);
    }
    m.files.push_back(f);
  }
  return m;
}

std::set<std::pair<std::string, std::string>> of_split(const Manifest& m, const std::string& s) {
  std::set<std::pair<std::string, std::string>> out;
  for (const ManifestFile& f : m.files)
    if (f.split == s)
      for (const TrajectoryRef& t : f.trajectories) {
        EXPECT_EQ(&m.files[t.file], &f) << "file index of " << f.path << "/" << t.group;
        out.emplace(f.path, t.group);
      }
  return out;
}

TEST(Split, WholeTrajectoriesDeterministicNeverOnBothSides) {
  const Manifest m = three_files();
  const Manifest a = split_by_trajectory(m, 0.3, 5);
  const auto train = of_split(a, "train"), test = of_split(a, "test");
  EXPECT_EQ(test.size(), 3u) << "round(10 * 0.3)";
  EXPECT_EQ(train.size(), 7u);
  for (const auto& t : test) EXPECT_EQ(train.count(t), 0u) << t.first << "/" << t.second;
  std::set<std::pair<std::string, std::string>> all = train;
  all.insert(test.begin(), test.end());
  EXPECT_EQ(all.size(), 10u) << "every trajectory on one side";
  // A pure function of (trajectories, fraction, seed); another seed gives another split.
  EXPECT_EQ(manifest_to_json(split_by_trajectory(m, 0.3, 5)).dump(0), manifest_to_json(a).dump(0));
  bool differs = false;
  for (uint64_t s = 6; s < 12 && !differs; ++s)
    differs = of_split(split_by_trajectory(m, 0.3, s), "test") != test;
  EXPECT_TRUE(differs);
  // Entries: per file its train groups then its test groups, in order; T kept.
  std::vector<std::string> order;
  for (const ManifestFile& f : a.files) {
    order.push_back(f.path);
    for (size_t i = 1; i < f.trajectories.size(); ++i)
      EXPECT_LT(f.trajectories[i - 1].T, f.trajectories[i].T) << "group order kept";
  }
  EXPECT_TRUE(std::is_sorted(order.begin(), order.end()));
  // The manifest round-trips, the file listed twice included.
  const Manifest back = manifest_from_json(manifest_to_json(a), "split");
  EXPECT_EQ(of_split(back, "test"), test);
  EXPECT_EQ(of_split(back, "train"), train);
}

TEST(Split, AtLeastOneTestTrajectoryAndOneTrainTrajectory) {
  const Manifest m = three_files();
  EXPECT_EQ(of_split(split_by_trajectory(m, 0.01, 1), "test").size(), 1u);
  EXPECT_EQ(of_split(split_by_trajectory(m, 0.99, 1), "train").size(), 1u);
  EXPECT_THROW(split_by_trajectory(m, 0.0, 1), std::invalid_argument);
  EXPECT_THROW(split_by_trajectory(m, 1.0, 1), std::invalid_argument);
  Manifest one;
  one.files.push_back({"x.hdf5", "train", {{0, "demo1", 5, 0, 0}}});
  try {
    split_by_trajectory(one, 0.5, 1);
    ADD_FAILURE() << "one trajectory cannot be split";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("at least 2"), std::string::npos) << e.what();
  }
}

TEST(Split, ManifestListingATrajectoryTwiceIsRejected) {
  Manifest m = three_files();
  m.files[2].trajectories.push_back(m.files[0].trajectories[0]);
  m.files[2].path = "a.hdf5";  // a.hdf5/demo1 now in two entries
  try {
    manifest_from_json(manifest_to_json(m), "dataset.json");
    ADD_FAILURE() << "accepted a trajectory listed twice";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("listed twice"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("dataset.json"), std::string::npos) << e.what();
  }
}

TEST(Split, OneFileOfTheAuthorsLayoutSplitOnDisk) {
  TempDir tmp;
  test::PaperLayout l;
  l.size = 16;
  l.num_actions = 15;
  test::paper_file(tmp.file("bigfish.hdf5"), {1, 2, 3, 4, 5, 6, 7, 8}, l, 12);
  const Dataset scanned = Dataset::open(tmp.path().string());
  EXPECT_TRUE(scanned.trajectories("test").empty()) << "one file, no 'test' in its name";
  write_manifest(tmp.path().string(), split_by_trajectory(scanned.manifest(), 0.25, 0));
  const Dataset ds = Dataset::open(tmp.path().string());
  EXPECT_FALSE(ds.manifest().scanned);
  EXPECT_EQ(ds.trajectories("test").size(), 2u);
  EXPECT_EQ(ds.trajectories("train").size(), 6u);
  EXPECT_EQ(ds.frames("train") + ds.frames("test"), scanned.frames());
  WindowOptions o;
  o.split = "test";
  WindowReader test(ds, o);
  o.split = "train";
  WindowReader train(ds, o);
  EXPECT_EQ(train.num_windows() + test.num_windows(), 8 * 12 + (1 + 8) * 8 / 2 - 8);
  for (const auto& t : test.touched()) EXPECT_EQ(train.touched().count(t), 0u) << t.second;
  int64_t top = -1;
  for (const WindowReader* r : {&train, &test})
    for (size_t i = 0; i < r->trajectories().size(); ++i)
      for (int64_t a : r->labels_of(i)) top = std::max(top, a);
  EXPECT_EQ(top, 14);
}

TEST(ActionCount, ExplicitThenStatedThenTaskThenLargestLabel) {
  Manifest m;
  m.env = "bigfish";
  EXPECT_EQ(resolve_action_count(0, m, 0, 14).count, 15);
  EXPECT_EQ(resolve_action_count(0, m, 0, 14).source, "the largest label + 1");
  EXPECT_EQ(resolve_action_count(20, m, 9, 14).count, 20);
  EXPECT_EQ(resolve_action_count(20, m, 9, 14).source, "model.num_actions");
  m.num_actions = 15;
  EXPECT_EQ(resolve_action_count(0, m, 9, 3).count, 15);
  m.num_actions = 0;
  m.env = "fish";
  EXPECT_EQ(resolve_action_count(0, m, 9, 3).count, 9);
  EXPECT_EQ(resolve_action_count(0, m, 9, 3).source, "task fish");
  EXPECT_THROW(resolve_action_count(0, m, 0, -1), std::runtime_error);
}

TEST(ActionCount, ALabelOutsideTheCountNamesFileGroupAndIndex) {
  const ActionCount c{9, "task fish"};
  EXPECT_NO_THROW(check_labels({0, 8, 3}, c, "f.hdf5", "demo2"));
  try {
    check_labels({0, 8, 3, 9, 1}, c, "f.hdf5", "demo2");
    ADD_FAILURE() << "label 9 accepted";
  } catch (const std::runtime_error& e) {
    const std::string w = e.what();
    for (const char* part :
         {"f.hdf5", "group 'demo2'", "field 'ta'", "index 3", "action 9", "0..8", "task fish"})
      EXPECT_NE(w.find(part), std::string::npos) << part << " in " << w;
  }
  EXPECT_THROW(check_labels({-1}, c, "f.hdf5", "demo1"), std::runtime_error);
}

TEST(ActionCount, AScannedFileStatesItsCount) {
  TempDir tmp;
  test::PaperLayout l;
  l.size = 8;
  test::paper_file(tmp.file("x.hdf5"), {1, 2}, l);
  hid_t f = H5Fopen(tmp.file("x.hdf5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  // As h5py writes f.attrs["num_actions"] = 15: a scalar int64.
  hid_t space = H5Screate(H5S_SCALAR);
  hid_t attr = H5Acreate2(f, "num_actions", H5T_STD_I64LE, space, H5P_DEFAULT, H5P_DEFAULT);
  const int64_t value = 15;
  ASSERT_GE(H5Awrite(attr, H5T_NATIVE_INT64, &value), 0);
  H5Aclose(attr);
  H5Sclose(space);
  H5Fclose(f);
  EXPECT_EQ(Dataset::open(tmp.path().string()).manifest().num_actions, 15);
}

}  // namespace
}  // namespace laof::data
