#pragma once
// Fixed ranges of a flat parameter (or gradient) buffer of n floats: the unit of the sharded
// reduction (issue 14). A job's `reduce_ranges` R is part of the job, like micro_shards: R
// contiguous ranges of ceil(ceil(n / R) / 16) * 16 floats each (the last one shorter),
// range r = [r * size, min(n, (r + 1) * size)). Every range is non-empty; an R that would
// leave one empty is an error naming the largest R the buffer allows.
#include <cstdint>
#include <vector>

namespace laof::nn {

struct FlatRange {
  int64_t begin = 0, end = 0;
  int64_t size() const { return end - begin; }
};

std::vector<FlatRange> flat_ranges(int64_t n, int ranges);

}  // namespace laof::nn
