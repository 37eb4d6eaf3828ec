#include "sys/allocator.h"

#include <malloc.h>

#include <stdexcept>

namespace laof::sys {

void keep_large_allocations() {
  if (mallopt(M_MMAP_THRESHOLD, static_cast<int>(kMmapThresholdBytes)) != 1)
    throw std::runtime_error("mallopt(M_MMAP_THRESHOLD) refused");
  if (mallopt(M_TRIM_THRESHOLD, static_cast<int>(kTrimBytes)) != 1)
    throw std::runtime_error("mallopt(M_TRIM_THRESHOLD) refused");
}

}  // namespace laof::sys
