// The inputs of PPO rollout tasks (transport/ppo_inputs.h): they round-trip, and a block that
// is cut short, names another group's size or holds a value that is not a whole number in
// range is refused with what is wrong.
#include "transport/ppo_inputs.h"

#include <gtest/gtest.h>

#include "common/error_of.h"

namespace laof::service {
namespace {

using laof::test::error_of;

jobs::PpoModel model() {
  methods::ModelConfig m;
  m.image_size = 8;
  m.impala_channels = {4, 8, 8};
  m.impala_features = 32;
  m.num_actions = 4;
  jobs::PpoConfig c;
  c.envs = 20;  // groups of 16 and 4
  return jobs::PpoModel(m, 4, c, nullptr);
}

TEST(PpoInputs, RoundTripAndRefusals) {
  const jobs::PpoModel m = model();
  std::vector<jobs::PpoCopy> copies(4);
  copies[1].episode = 7;
  copies[1].actions = {3, 0, 2};
  std::vector<float> wire;
  append_rollout_input(wire, 1, 12, copies);
  const float* p = wire.data();
  const RolloutInput in = read_rollout_input(p, wire.data() + wire.size(), m);
  EXPECT_EQ(p, wire.data() + wire.size());
  EXPECT_EQ(in.group, 1);
  EXPECT_EQ(in.iteration, 12);
  ASSERT_EQ(in.copies.size(), 4u);
  EXPECT_EQ(in.copies[1].episode, 7u);
  EXPECT_EQ(in.copies[1].actions, (std::vector<int>{3, 0, 2}));
  auto refusal = [&](std::vector<float> w) {
    return error_of([&] {
      const float* q = w.data();
      (void)read_rollout_input(q, w.data() + w.size(), m);
    });
  };
  std::vector<float> cut(wire.begin(), wire.end() - 1);
  EXPECT_NE(refusal(cut).find("ends before its copy 19 replay length"), std::string::npos)
      << refusal(cut);
  std::vector<float> bad = wire;
  bad[2 + 2 + 2] = 4.f;  // copy 17's first action
  EXPECT_NE(refusal(bad).find("copy 17 action 4.000000 is not a whole number in [0, 4)"),
            std::string::npos)
      << refusal(bad);
  bad = wire;
  bad[1] = 1.5f;
  EXPECT_NE(refusal(bad).find("iteration 1.500000"), std::string::npos) << refusal(bad);
  bad = wire;
  bad[0] = 2.f;
  EXPECT_NE(refusal(bad).find("group 2.000000 is not a whole number in [0, 2)"), std::string::npos);
  EXPECT_NE(error_of([&] {
              std::vector<float> w;
              append_rollout_input(w, 0, int64_t{1} << 24, copies);
            }).find("iteration 16777216 is not below 2^24"),
            std::string::npos);
}

}  // namespace
}  // namespace laof::service
