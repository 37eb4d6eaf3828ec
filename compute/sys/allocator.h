#pragma once
// Keeps large allocations in the heap instead of one mmap / munmap per allocation.
//
// Every tensor chunk costs two ~1 MiB buffers per process (Cyclone's serialized sample on the
// sending side, the deserialized sample on the receiving side), plus our own tensors of a few
// MB, all freed again within a step. glibc serves blocks above its mmap threshold with a fresh
// mmap and trims a large free heap top back to the kernel, so each step touches new pages: on
// this VM that was ~200 page faults per 3 MB transfer and a parameter sync 2-5x slower than with
// the memory kept (measured with a two-process Cyclone microbenchmark; README, "Measured"). Both
// knobs must be set together: fixing one disables glibc's dynamic adjustment of the other.
// Flow jobs gain the same way: they allocate and free 0.1-10 MB buffers (pyramids, flows,
// renders) for every step and trajectory (`laof flow extract` and `laof bench flow` call it).
// Cost: up to kTrimBytes of freed memory stays mapped in the process.
namespace laof::sys {

inline constexpr unsigned long kMmapThresholdBytes = 32ul << 20;  // glibc's maximum
inline constexpr unsigned long kTrimBytes = 256ul << 20;

// Call once at program start, before threads exist; throws if glibc refuses a setting.
void keep_large_allocations();

}  // namespace laof::sys
