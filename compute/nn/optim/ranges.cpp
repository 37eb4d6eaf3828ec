#include "nn/optim/ranges.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace laof::nn {

std::vector<FlatRange> flat_ranges(int64_t n, int ranges) {
  if (ranges < 1) throw std::invalid_argument("reduce_ranges must be >= 1");
  if (n < 1) throw std::invalid_argument("flat_ranges: an empty buffer");
  const int64_t per = (n + ranges - 1) / ranges;
  const int64_t size = (per + 15) / 16 * 16;
  std::vector<FlatRange> v;
  v.reserve(static_cast<size_t>(ranges));
  for (int r = 0; r < ranges; ++r) {
    const int64_t b = std::min(n, r * size), e = std::min(n, (r + 1) * size);
    if (e <= b)
      throw std::invalid_argument("reduce_ranges " + std::to_string(ranges) + " leaves range " +
                                  std::to_string(r) + " of a buffer of " + std::to_string(n) +
                                  " floats empty (ranges are multiples of 16 floats: at most " +
                                  std::to_string((n + 15) / 16) + ")");
    v.push_back({b, e});
  }
  return v;
}

}  // namespace laof::nn
