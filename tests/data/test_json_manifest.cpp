// The manifest: written and read back (io/json.h); its errors name the file and member.
#include <gtest/gtest.h>

#include <fstream>
#include <stdexcept>

#include "data/dataset.h"
#include "data_test_util.h"

namespace laof::data {
namespace {

TEST(Manifest, RoundTrip) {
  test::TempDir tmp;
  Manifest m;
  m.env = "reach";
  m.seed = 12345678901234567ull;
  m.knobs = {{"obs_size", "64"}, {"joints", "3"}};
  m.generator = {{"epsilon", "0.1"}};
  m.has_return_levels = true;
  m.random_return = 0.04;
  m.expert_return = 0.81;
  m.return_episodes = 32;
  ManifestFile f{"train-00000.hdf5", "train", {}};
  TrajectoryRef r;
  r.group = "demo1";
  r.T = 10;
  r.ret = 1;
  r.episode = 4;
  f.trajectories.push_back(r);
  m.files.push_back(f);
  write_manifest(tmp.path().string(), m);
  EXPECT_EQ(tmp.listing(), std::vector<std::string>{"dataset.json"});
  const Manifest back = read_manifest(tmp.file("dataset.json"));
  EXPECT_EQ(back.env, "reach");
  EXPECT_EQ(back.seed, m.seed);
  EXPECT_EQ(back.knobs, m.knobs);
  EXPECT_EQ(back.generator, m.generator);
  EXPECT_DOUBLE_EQ(back.expert_return, 0.81);
  ASSERT_EQ(back.files.size(), 1u);
  EXPECT_EQ(back.files[0].trajectories[0].group, "demo1");
  EXPECT_EQ(back.files[0].trajectories[0].T, 10);
  EXPECT_EQ(back.files[0].trajectories[0].episode, 4);
  // A name that is not UTF-8 cannot go into JSON: the error names the manifest.
  m.files[0].path = "train-\xff.hdf5";
  try {
    write_manifest(tmp.path().string(), m);
    ADD_FAILURE() << "wrote a manifest with a non-UTF-8 name";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(tmp.file("dataset.json") + ": cannot write", 0), 0u)
        << e.what();
  }
  EXPECT_EQ(tmp.listing(), std::vector<std::string>{"dataset.json"});  // nothing left behind
}

// A mis-typed member names the manifest and the member, with the type it should have.
TEST(Manifest, MisTypedMembersNameTheFileAndMember) {
  test::TempDir tmp;
  const std::string head =
      R"({"format": "laof-dataset", "version": 1, "env": "fish", "seed": 1, "files": [)"
      R"({"path": "a.hdf5", "split": "train", "trajectories": [)";
  auto err = [&](const std::string& traj) {
    std::ofstream(tmp.file("dataset.json")) << head << traj << "]}]}";
    try {
      read_manifest(tmp.file("dataset.json"));
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(err(R"({"group": "demo1", "T": 1.5})"),
            tmp.file("dataset.json") + ": files[0].trajectories[0].T is not an integer");
  EXPECT_EQ(err(R"({"group": "demo1", "T": 3, "return": "7"})"),
            tmp.file("dataset.json") + ": files[0].trajectories[0].return is not a number");
  EXPECT_EQ(err(R"({"T": 3})"),
            tmp.file("dataset.json") + ": files[0].trajectories[0] has no member 'group'");
  EXPECT_EQ(err(R"({"group": "demo1", "T": 3, "episode": 2})"), "");
}

}  // namespace
}  // namespace laof::data
