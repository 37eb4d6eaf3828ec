#include "nn/rng.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace laof::nn {
namespace {
constexpr uint32_t lo32(uint64_t v) {
  return static_cast<uint32_t>(v);
}
constexpr uint32_t hi32(uint64_t v) {
  return static_cast<uint32_t>(v >> 32);
}
constexpr uint32_t kHashTag = 0x6c616f66u;               // "laof"
constexpr uint64_t kStreamSalt = 0x53545245414d4944ull;  // "STREAMID"
constexpr float kTwoPowMinus24 = 1.0f / 16777216.0f;     // 2^-24
constexpr double kTwoPowMinus24d = 1.0 / 16777216.0;

// Random123's published known-answer vectors, checked at compile time.
static_assert(philox4x32({0, 0, 0, 0}, {0, 0}) ==
              std::array<uint32_t, 4>{0x6627e8d5u, 0xe169c58du, 0xbc57ac4cu, 0x9b00dbd8u});
static_assert(philox4x32({0xffffffffu, 0xffffffffu, 0xffffffffu, 0xffffffffu},
                         {0xffffffffu, 0xffffffffu}) ==
              std::array<uint32_t, 4>{0x408f276du, 0x41c83b0eu, 0xa20bc7c6u, 0x6d5451fdu});
static_assert(philox4x32({0x243f6a88u, 0x85a308d3u, 0x13198a2eu, 0x03707344u},
                         {0xa4093822u, 0x299f31d0u}) ==
              std::array<uint32_t, 4>{0xd16cfe09u, 0x94fdccebu, 0x5001e420u, 0x24126ea1u});
}  // namespace

uint64_t hash_u64_span(uint64_t seed, std::span<const uint64_t> values) {
  uint64_t h = seed;
  for (size_t i = 0; i < values.size(); ++i) {
    const uint64_t v = values[i];
    const auto r = philox4x32({lo32(v), hi32(v), lo32(i), kHashTag}, {lo32(h), hi32(h)});
    h = r[0] | (static_cast<uint64_t>(r[1]) << 32);
  }
  return h;
}

uint64_t CounterRng::stream_id(std::span<const uint64_t> ids) {
  return ids.empty() ? 0 : hash_u64_span(kStreamSalt, ids);
}

uint32_t CounterRng::next_u32() {
  const uint64_t n = state_.counter++;
  const uint64_t block = n >> 2;
  if (!cache_valid_ || cache_block_ != block || cache_seed_ != state_.seed ||
      cache_stream_ != state_.stream) {
    cache_ = philox4x32({lo32(block), hi32(block), lo32(state_.stream), hi32(state_.stream)},
                        {lo32(state_.seed), hi32(state_.seed)});
    cache_valid_ = true;
    cache_block_ = block;
    cache_seed_ = state_.seed;
    cache_stream_ = state_.stream;
  }
  return cache_[n & 3];
}

uint64_t CounterRng::next_u64() {
  const uint64_t a = next_u32();
  const uint64_t b = next_u32();
  return a | (b << 32);
}

float CounterRng::uniform() {
  return static_cast<float>(next_u32() >> 8) * kTwoPowMinus24;
}

float CounterRng::normal() {
  const uint32_t a = next_u32();
  const uint32_t b = next_u32();
  const double u1 = static_cast<double>((a >> 8) + 1) * kTwoPowMinus24d;  // (0, 1]
  const double u2 = static_cast<double>(b >> 8) * kTwoPowMinus24d;        // [0, 1)
  const double r = std::sqrt(-2.0 * std::log(u1));
  return static_cast<float>(r * std::cos(2.0 * std::numbers::pi * u2));
}

uint64_t CounterRng::uniform_index(uint64_t n) {
  if (n == 0) throw std::invalid_argument("CounterRng::uniform_index: n must be >= 1");
  const uint64_t threshold = (0 - n) % n;  // 2^64 mod n
  for (;;) {
    const uint64_t x = next_u64();
    if (x >= threshold) return x % n;
  }
}

}  // namespace laof::nn
