#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <set>
#include <stdexcept>
#include <vector>

#include "nn/rng.h"

namespace laof::nn {
namespace {

using U4 = std::array<uint32_t, 4>;

// Known-answer vectors of the Random123 distribution (kat_vectors, philox4x32 10 rounds).
TEST(RngPhilox, KnownAnswerZero) {
  EXPECT_EQ(philox4x32({0, 0, 0, 0}, {0, 0}),
            (U4{0x6627e8d5u, 0xe169c58du, 0xbc57ac4cu, 0x9b00dbd8u}));
}

TEST(RngPhilox, KnownAnswerAllOnes) {
  EXPECT_EQ(
      philox4x32({0xffffffffu, 0xffffffffu, 0xffffffffu, 0xffffffffu}, {0xffffffffu, 0xffffffffu}),
      (U4{0x408f276du, 0x41c83b0eu, 0xa20bc7c6u, 0x6d5451fdu}));
}

TEST(RngPhilox, KnownAnswerPi) {
  EXPECT_EQ(
      philox4x32({0x243f6a88u, 0x85a308d3u, 0x13198a2eu, 0x03707344u}, {0xa4093822u, 0x299f31d0u}),
      (U4{0xd16cfe09u, 0x94fdccebu, 0x5001e420u, 0x24126ea1u}));
}

TEST(RngPhilox, IsConstexpr) {
  constexpr U4 r = philox4x32({0, 0, 0, 0}, {0, 0});
  static_assert(r[0] == 0x6627e8d5u);
  EXPECT_EQ(r[3], 0x9b00dbd8u);
}

TEST(RngCounter, WordsAreThePhiloxBlocksOfTheStream) {
  CounterRng rng(0x0123456789abcdefull, {7, 3});
  const uint64_t s = rng.stream();
  EXPECT_EQ(s, CounterRng::stream_id(std::vector<uint64_t>{7, 3}));
  for (uint64_t block = 0; block < 3; ++block) {
    const U4 expect = philox4x32(
        {static_cast<uint32_t>(block), 0, static_cast<uint32_t>(s), static_cast<uint32_t>(s >> 32)},
        {0x89abcdefu, 0x01234567u});
    for (int k = 0; k < 4; ++k) EXPECT_EQ(rng.next_u32(), expect[static_cast<size_t>(k)]);
  }
  EXPECT_EQ(rng.counter(), 12u);
}

TEST(RngCounter, NoStreamIdsMeansStreamZero) {
  CounterRng rng(5);
  EXPECT_EQ(rng.stream(), 0u);
  EXPECT_EQ(rng.next_u32(), philox4x32({0, 0, 0, 0}, {5, 0})[0]);
}

TEST(RngCounter, SameInputsSameSequence) {
  CounterRng a(42, {1, 2}), b(42, {1, 2});
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(a.next_u32(), b.next_u32());
}

TEST(RngCounter, StreamsDifferByIdAndSeed) {
  const std::vector<CounterRng> rngs = {
      CounterRng(42, {0, 0}), CounterRng(42, {0, 1}), CounterRng(42, {1, 0}),   CounterRng(42, {0}),
      CounterRng(42, {}),     CounterRng(43, {0, 0}), CounterRng(42, {0, 0, 0})};
  std::set<uint64_t> streams;
  std::set<std::vector<uint32_t>> firsts;
  for (CounterRng r : rngs) {
    streams.insert(r.seed() * 0x9E3779B97F4A7C15ull ^ r.stream());
    std::vector<uint32_t> v;
    for (int i = 0; i < 8; ++i) v.push_back(r.next_u32());
    firsts.insert(v);
  }
  EXPECT_EQ(streams.size(), rngs.size());
  EXPECT_EQ(firsts.size(), rngs.size());
}

TEST(RngCounter, StateSaveRestoreReproducesSequence) {
  CounterRng rng(99, {12, 4});
  for (int i = 0; i < 37; ++i) rng.next_u32();  // odd position inside a block
  (void)rng.normal();
  (void)rng.uniform_index(1000);
  const RngState saved = rng.state();
  std::vector<uint32_t> expect;
  std::vector<float> expect_f;
  for (int i = 0; i < 100; ++i) {
    expect.push_back(rng.next_u32());
    expect_f.push_back(rng.normal());
    expect_f.push_back(rng.uniform());
  }

  CounterRng restored(saved);
  EXPECT_EQ(restored.state(), saved);
  CounterRng other(1, {2});
  other.next_u32();  // fill its block cache with something else
  other.set_state(saved);
  for (int i = 0; i < 100; ++i) {
    const uint32_t e = expect[static_cast<size_t>(i)];
    ASSERT_EQ(restored.next_u32(), e);
    ASSERT_EQ(other.next_u32(), e);
    const float n = expect_f[static_cast<size_t>(2 * i)];
    const float u = expect_f[static_cast<size_t>(2 * i + 1)];
    ASSERT_EQ(restored.normal(), n);
    ASSERT_EQ(other.normal(), n);
    ASSERT_EQ(restored.uniform(), u);
    ASSERT_EQ(other.uniform(), u);
  }
  EXPECT_EQ(restored.state(), rng.state());

  // Rebuilding from (seed, stream ids) and the counter alone works too.
  CounterRng rebuilt(99, {12, 4});
  rebuilt.set_counter(saved.counter);
  EXPECT_EQ(rebuilt.next_u32(), expect[0]);
}

TEST(RngCounter, SetCounterJumps) {
  CounterRng a(3, {1}), b(3, {1});
  for (int i = 0; i < 1001; ++i) a.next_u32();
  b.set_counter(1001);
  EXPECT_EQ(a.next_u32(), b.next_u32());
}

TEST(RngCounter, WordCountsPerCall) {
  CounterRng rng(1, {});
  rng.uniform();
  EXPECT_EQ(rng.counter(), 1u);
  rng.normal();
  EXPECT_EQ(rng.counter(), 3u);
  rng.next_u64();
  EXPECT_EQ(rng.counter(), 5u);
}

TEST(RngCounter, UniformInRangeAndRoughlyUniform) {
  CounterRng rng(2024, {0});
  const int n = 100000;
  double sum = 0, sum2 = 0;
  std::array<int, 10> bins{};
  for (int i = 0; i < n; ++i) {
    const float u = rng.uniform();
    ASSERT_GE(u, 0.0f);
    ASSERT_LT(u, 1.0f);
    // 24-bit values: u * 2^24 is an integer.
    ASSERT_EQ(std::floor(u * 16777216.0f), u * 16777216.0f);
    sum += u;
    sum2 += static_cast<double>(u) * u;
    ++bins[static_cast<size_t>(u * 10)];
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  EXPECT_NEAR(mean, 0.5, 0.005);  // sd of the mean ~0.0009
  EXPECT_NEAR(var, 1.0 / 12, 0.003);
  for (int b : bins) EXPECT_NEAR(b, n / 10, 600);  // sd ~95
}

TEST(RngCounter, UniformExtremes) {
  // uniform() is (w >> 8) * 2^-24: 0 for the smallest word and 1 - 2^-24 for the largest.
  EXPECT_EQ(static_cast<float>(0xffffffffu >> 8) / 16777216.0f, 1.0f - 1.0f / 16777216.0f);
}

TEST(RngCounter, NormalMeanAndVariance) {
  CounterRng rng(7, {1, 2});
  const int n = 100000;
  double sum = 0, sum2 = 0, sum4 = 0;
  int beyond2 = 0;
  for (int i = 0; i < n; ++i) {
    const double z = rng.normal();
    ASSERT_TRUE(std::isfinite(z));
    sum += z;
    sum2 += z * z;
    sum4 += z * z * z * z;
    if (std::abs(z) > 2) ++beyond2;
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  EXPECT_NEAR(mean, 0.0, 0.015);  // sd ~0.003
  EXPECT_NEAR(var, 1.0, 0.02);    // sd ~0.0045
  EXPECT_NEAR(sum4 / n, 3.0, 0.15);
  EXPECT_NEAR(beyond2 / static_cast<double>(n), 0.0455, 0.004);
}

TEST(RngCounter, NormalIsDeterministic) {
  CounterRng a(11, {5}), b(11, {5});
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(a.normal(), b.normal());
}

TEST(RngCounter, UniformIndexBoundsAndUnbiased) {
  CounterRng rng(5, {9});
  EXPECT_THROW(rng.uniform_index(0), std::invalid_argument);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(rng.uniform_index(1), 0u);
  std::array<int, 7> counts{};
  const int n = 70000;
  for (int i = 0; i < n; ++i) {
    const uint64_t k = rng.uniform_index(7);
    ASSERT_LT(k, 7u);
    ++counts[static_cast<size_t>(k)];
  }
  for (int c : counts) EXPECT_NEAR(c, n / 7, 500);  // sd ~92
  // Large n near 2^64 (where a plain modulo would be badly biased): stays in range, and values
  // land in both halves of the range about equally.
  const uint64_t big = (uint64_t{1} << 63) + (uint64_t{1} << 62);  // 1.5 * 2^63
  int low = 0;
  for (int i = 0; i < 10000; ++i) {
    const uint64_t k = rng.uniform_index(big);
    ASSERT_LT(k, big);
    if (k < big / 2) ++low;
  }
  EXPECT_NEAR(low, 5000, 250);  // a modulo draw would give ~6667
  const uint64_t max = ~uint64_t{0};
  for (int i = 0; i < 100; ++i) EXPECT_LT(rng.uniform_index(max), max);
}

TEST(RngHash, DeterministicAndSensitiveToEveryInput) {
  EXPECT_EQ(hash_u64(1, 2, 3), hash_u64(1, 2, 3));
  EXPECT_EQ(hash_u64(1), 1u);
  std::set<uint64_t> seen = {hash_u64(1, 2, 3),   hash_u64(2, 2, 3), hash_u64(1, 3, 3),
                             hash_u64(1, 2, 4),   hash_u64(1, 3, 2), hash_u64(1, 2),
                             hash_u64(1, 2, 3, 0)};
  EXPECT_EQ(seen.size(), 7u);
  // Explicit definition for one value.
  const auto r = philox4x32({2, 0, 0, 0x6c616f66u}, {1, 0});
  EXPECT_EQ(hash_u64(1, 2), r[0] | (static_cast<uint64_t>(r[1]) << 32));
  const std::vector<uint64_t> v = {2, 3};
  EXPECT_EQ(hash_u64_span(1, v), hash_u64(1, 2, 3));
}

TEST(RngHash, BitsLookBalanced) {
  // Over many (step, shard) pairs each output bit is set about half of the time.
  std::array<int, 64> ones{};
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const uint64_t h =
        hash_u64(123, static_cast<uint64_t>(i / 100), static_cast<uint64_t>(i % 100));
    for (int b = 0; b < 64; ++b) ones[static_cast<size_t>(b)] += static_cast<int>((h >> b) & 1);
  }
  for (int c : ones) EXPECT_NEAR(c, n / 2, 500);  // sd ~71
}

}  // namespace
}  // namespace laof::nn
