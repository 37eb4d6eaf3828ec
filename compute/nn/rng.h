#pragma once
// Counter-based random numbers: Philox4x32-10 (Salmon, Moraes, Dror, Shaw, "Parallel random
// numbers: as easy as 1, 2, 3", SC'11), plus a small stream class and a stateless hash built on it.
//
// Everything here is a pure function of its inputs: the same (seed, stream ids, counter) gives
// the same numbers on every run, thread and machine. next_u32(), uniform() and uniform_index()
// are integer/bit exact everywhere; normal() uses std::log/std::sqrt/std::cos in double and is
// reproducible wherever the math library is the same (bitwise across libms is not promised).
#include <array>
#include <cstdint>
#include <initializer_list>
#include <span>

namespace laof::nn {

namespace philox_detail {
inline constexpr uint32_t kM0 = 0xD2511F53u;  // multiplier applied to counter word 0
inline constexpr uint32_t kM1 = 0xCD9E8D57u;  // multiplier applied to counter word 2
inline constexpr uint32_t kW0 = 0x9E3779B9u;  // Weyl key increment, key word 0 (golden ratio)
inline constexpr uint32_t kW1 = 0xBB67AE85u;  // Weyl key increment, key word 1 (sqrt(3) - 1)
}  // namespace philox_detail

// Philox4x32 with 10 rounds. With c = counter and k = key, one round computes
//   (hi0, lo0) = 64-bit product M0 * c[0],  (hi1, lo1) = 64-bit product M1 * c[2]
//   c = { hi1 ^ c[1] ^ k[0],  lo1,  hi0 ^ c[3] ^ k[1],  lo0 }
// and between rounds the key is bumped: k[0] += W0, k[1] += W1 (mod 2^32). The result is the
// counter after 10 rounds (the key is bumped 9 times). A bijection of the counter for each key.
constexpr std::array<uint32_t, 4> philox4x32(std::array<uint32_t, 4> counter,
                                             std::array<uint32_t, 2> key) {
  using namespace philox_detail;
  for (int round = 0; round < 10; ++round) {
    if (round > 0) {
      key[0] += kW0;
      key[1] += kW1;
    }
    const uint64_t p0 = static_cast<uint64_t>(kM0) * counter[0];
    const uint64_t p1 = static_cast<uint64_t>(kM1) * counter[2];
    const auto hi0 = static_cast<uint32_t>(p0 >> 32), lo0 = static_cast<uint32_t>(p0);
    const auto hi1 = static_cast<uint32_t>(p1 >> 32), lo1 = static_cast<uint32_t>(p1);
    counter = {hi1 ^ counter[1] ^ key[0], lo1, hi0 ^ counter[3] ^ key[1], lo0};
  }
  return counter;
}

// Stateless 64-bit hash of (seed, values...), e.g. hash_u64(seed, step, shard) to choose data.
// Computed as: h = seed; then for each value v_i (i = 0, 1, ...):
//   r = philox4x32({lo32(v_i), hi32(v_i), lo32(i), 0x6c616f66}, {lo32(h), hi32(h)})
//   h = r[0] | (uint64_t(r[1]) << 32)
// and the result is the final h. So the value order and count both matter; with no values the
// result is the seed itself.
uint64_t hash_u64_span(uint64_t seed, std::span<const uint64_t> values);

template <typename... Ts>
uint64_t hash_u64(uint64_t seed, Ts... values) {
  const std::array<uint64_t, sizeof...(Ts)> v{static_cast<uint64_t>(values)...};
  return hash_u64_span(seed, std::span<const uint64_t>(v.data(), v.size()));
}

// The whole state of a CounterRng: restoring it reproduces the rest of the sequence exactly.
struct RngState {
  uint64_t seed = 0;     // the Philox key: {lo32(seed), hi32(seed)}
  uint64_t stream = 0;   // counter words 2 and 3, derived from the stream ids
  uint64_t counter = 0;  // how many 32-bit words have been drawn so far
  friend bool operator==(const RngState&, const RngState&) = default;
};

// A stream of random numbers identified by (seed, stream ids), e.g. CounterRng(seed, {step,
// shard}). Word number n (n = 0, 1, ...) of the stream is
//   philox4x32({lo32(n / 4), hi32(n / 4), lo32(stream), hi32(stream)}, {lo32(seed),
//   hi32(seed)})[n % 4]
// where stream = stream_id(ids). Distinct seeds give unrelated streams (different keys); distinct
// id lists give distinct streams except with probability ~2^-64 per pair (stream_id is a hash).
// A stream has 2^64 words (the counter wraps after that). Not thread-safe; cheap to copy.
class CounterRng {
 public:
  explicit CounterRng(uint64_t seed, std::initializer_list<uint64_t> stream_ids = {})
      : CounterRng(seed, std::span<const uint64_t>(stream_ids.begin(), stream_ids.size())) {}
  CounterRng(uint64_t seed, std::span<const uint64_t> stream_ids)
      : state_{seed, stream_id(stream_ids), 0} {}
  explicit CounterRng(const RngState& state) : state_(state) {}

  // stream = 0 for no ids, else hash_u64_span(0x53545245414d4944 ("STREAMID"), ids).
  static uint64_t stream_id(std::span<const uint64_t> ids);

  const RngState& state() const { return state_; }
  void set_state(const RngState& s) { state_ = s; }
  uint64_t seed() const { return state_.seed; }
  uint64_t stream() const { return state_.stream; }
  uint64_t counter() const { return state_.counter; }   // words drawn so far
  void set_counter(uint64_t c) { state_.counter = c; }  // jump anywhere in the stream (O(1))

  // Word number counter() of the stream; then counter() += 1.
  uint32_t next_u32();
  // Two words a (first), b: a | (uint64_t(b) << 32).
  uint64_t next_u64();
  // One word w: (w >> 8) * 2^-24, exactly representable, in [0, 1).
  float uniform();
  // Box-Muller from two words a (first) and b: u1 = ((a >> 8) + 1) * 2^-24 in (0, 1],
  // u2 = (b >> 8) * 2^-24, result float(sqrt(-2 ln u1) * cos(2 pi u2)) computed in double.
  // Always consumes exactly two words (the sine half is not cached, so the state stays
  // (seed, stream, counter)).
  float normal();
  // Uniform in [0, n) without bias, n >= 1 (n == 0 throws std::invalid_argument). Rejection
  // sampling on next_u64(): draws x until x >= 2^64 mod n, returns x mod n. Consumes 2 words per
  // try; the expected number of tries is < 2.
  uint64_t uniform_index(uint64_t n);

 private:
  RngState state_;
  // The last Philox block computed, so four consecutive words cost one block. Not part of the
  // state: it is only used when (seed, stream, block) all match.
  bool cache_valid_ = false;
  uint64_t cache_seed_ = 0, cache_stream_ = 0, cache_block_ = 0;
  std::array<uint32_t, 4> cache_{};
};

}  // namespace laof::nn
