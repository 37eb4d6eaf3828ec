// The numerics fingerprint (issue 14 defect 5): the same bits every time, a different hash as
// soon as one bit of the gradient differs, and the same gradient that training computes.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <limits>

#include "jobs/job_spec.h"
#include "jobs/numerics_fingerprint.h"
#include "nn/shards.h"

namespace laof::jobs {
namespace {

TEST(NumericsFingerprint, IsTheSameBitsTwiceAndWellUnderASecond) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string a = numerics_fingerprint(0);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_TRUE(is_fingerprint(a)) << a;
  EXPECT_EQ(numerics_fingerprint(0), a);
  EXPECT_LT(s, 1.0) << "the fingerprint runs at every worker start";
}

TEST(NumericsFingerprint, IsTheHashOfTheShardGradientTrainingComputes) {
  // Built like a service job (any thread count: shard gradients do not depend on it).
  const TrainingRun run(training_setup(parse_spec(kFingerprintSpec)), 2);
  nn::ShardBuffers out;
  out.reset(run.model.store(), methods::kNumMetrics);
  run.trainer.shard_gradient(0, 0, out);
  EXPECT_EQ(numerics_fingerprint(0), gradient_fingerprint(out.grads, out.stats));
}

TEST(NumericsFingerprint, ChangesWhenOneBitOfTheGradientChanges) {
  std::vector<float> g = {1.f, -2.5f, 3.25f}, st = {0.5f};
  const std::string base = gradient_fingerprint(g, st);
  // SHA-256 of no bytes (FIPS 180-2): the hash covers exactly the floats given.
  EXPECT_EQ(gradient_fingerprint({}, {}),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(gradient_fingerprint(g, st), base);
  std::vector<float> g2 = g;
  g2[1] = std::nextafter(g2[1], 0.f);
  EXPECT_NE(gradient_fingerprint(g2, st), base);
  std::vector<float> st2 = {std::nextafter(0.5f, 1.f)};
  EXPECT_NE(gradient_fingerprint(g, st2), base);
  // The test-only salt moves the real gradient, so it changes the fingerprint too.
  const std::string plain = numerics_fingerprint(0);
  EXPECT_NE(numerics_fingerprint(1), plain);
  EXPECT_NE(numerics_fingerprint(-1), plain);
  EXPECT_NE(numerics_fingerprint(1), numerics_fingerprint(-1));
}

TEST(NumericsFingerprint, SaltFromTheEnvironmentIsAnIntegerOrAnError) {
  ::unsetenv("LAOF_TEST_FINGERPRINT_SALT");
  EXPECT_EQ(fingerprint_salt_from_env(), 0);
  ::setenv("LAOF_TEST_FINGERPRINT_SALT", "3", 1);
  EXPECT_EQ(fingerprint_salt_from_env(), 3);
  ::setenv("LAOF_TEST_FINGERPRINT_SALT", "x", 1);
  EXPECT_THROW(fingerprint_salt_from_env(), std::invalid_argument);
  ::setenv("LAOF_TEST_FINGERPRINT_SALT", "5000", 1);
  EXPECT_THROW(fingerprint_salt_from_env(), std::invalid_argument);
  ::unsetenv("LAOF_TEST_FINGERPRINT_SALT");
}

TEST(NumericsFingerprint, FormIsSixtyFourLowercaseHexDigits) {
  EXPECT_TRUE(is_fingerprint(std::string(64, 'a')));
  EXPECT_FALSE(is_fingerprint(std::string(64, 'A')));
  EXPECT_FALSE(is_fingerprint(std::string(63, '0')));
  EXPECT_FALSE(is_fingerprint("any"));
}

}  // namespace
}  // namespace laof::jobs
