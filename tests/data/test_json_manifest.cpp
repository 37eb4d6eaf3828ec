// The JSON reader / writer and the manifest.
#include <gtest/gtest.h>

#include <stdexcept>

#include "data/dataset.h"
#include "data/json.h"
#include "data_test_util.h"

namespace laof::data {
namespace {

TEST(Json, RoundTripKeepsOrderAndExactIntegers) {
  const std::string text =
      R"({"b": 1, "a": [1, 2.5, -3e2, true, false, null], "s": "x\"y\\z\n\u00e9\ud83d\ude00", "u": 18446744073709551615, "o": {}})";
  const Json j = Json::parse(text);
  EXPECT_EQ(j.members()[0].first, "b");
  EXPECT_EQ(j.at("u").as_u64(), 18446744073709551615ull);
  EXPECT_DOUBLE_EQ(j.at("a")[2].as_double(), -300);
  EXPECT_EQ(j.at("s").as_string(), "x\"y\\z\n\xc3\xa9\xf0\x9f\x98\x80");
  const Json back = Json::parse(j.dump());
  EXPECT_EQ(back.dump(), j.dump());
  EXPECT_EQ(Json::parse(j.dump(2)).dump(), j.dump());
  EXPECT_EQ(Json::number(0.1).as_double(), 0.1);
  EXPECT_EQ(Json::number(int64_t{-5}).as_i64(), -5);
}

TEST(Json, ErrorsSayWhere) {
  for (const char* bad : {"", "{", "[1,]", "{\"a\" 1}", "01", "\"abc", "[1] x", "{\"a\":tru}",
                          "\"\\ud800\"", "-", "1.", "\"\x01\""}) {
    try {
      Json::parse(bad);
      ADD_FAILURE() << "accepted: " << bad;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("line"), std::string::npos) << e.what();
    }
  }
  std::string deep(100, '[');
  EXPECT_THROW(Json::parse(deep), std::runtime_error);
  const Json j = Json::parse("{\"n\": -1, \"s\": \"x\"}");
  EXPECT_THROW(j.at("n").as_u64("n"), std::runtime_error);
  EXPECT_THROW(j.at("s").as_double("s"), std::runtime_error);
  EXPECT_THROW(j.at("missing"), std::runtime_error);
}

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
}

}  // namespace
}  // namespace laof::data
