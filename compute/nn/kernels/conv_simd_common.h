// Shared pieces of the AVX-512 convolution kernels (conv_simd*.cpp; overview in conv_simd.cpp):
// the lane count and masks, the compile-time loop the register tiles are written with, and the
// Slot (one 16-pixel output vector) that both engines iterate over. Internal; AVX-512 only.
#pragma once

#if defined(__AVX512F__)
#include <immintrin.h>

#include <utility>

namespace laof::nn::kernels::detail::simd {

constexpr int kLanes = 16;

inline long round_up(long v, long m) {
  return (v + m - 1) / m * m;
}

inline __mmask16 lane_mask(long valid) {
  return valid >= kLanes ? static_cast<__mmask16>(0xFFFF)
                         : static_cast<__mmask16>((1u << valid) - 1u);
}

// Compile-time loop: f(std::integral_constant<int, I>) for I = 0..N-1. Register tiles index
// their accumulator arrays only with these constants; with plain loops GCC 12 sometimes keeps
// the array in memory (late SRA runs before the loops are unrolled) and stores every
// accumulator back to the stack on each iteration.
// The loop bodies are lambdas marked LAOF_INLINE: they must be inlined before SRA runs.
#define LAOF_INLINE __attribute__((always_inline))
template <int N, class F>
inline LAOF_INLINE void static_for(F&& f) {
  [&]<int... I>(std::integer_sequence<int, I...>) LAOF_INLINE {
    (f(std::integral_constant<int, I>{}), ...);
  }
  (std::make_integer_sequence<int, N>{});
}

// Forces v into a register: stops GCC from folding a load into every FMA that uses it as a
// memory operand (which turns one load per tile column into one load per FMA).
inline LAOF_INLINE void keep_in_register(__m512& v) {
  __asm__("" : "+v"(v));
}

// One 16-lane vector of output pixels: offset of its first pixel in the source (for tap
// offset 0), offset in the output (channel 0), valid-lane mask.
struct Slot {
  long ioff;
  long ooff;
  __mmask16 mask;
};

}  // namespace laof::nn::kernels::detail::simd

#endif  // __AVX512F__
