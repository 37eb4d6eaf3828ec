#include "nn/kernels/flops.h"

#include <atomic>

namespace laof::nn::kernels {
namespace {
std::atomic<uint64_t> g_flops{0};
}

void add_flops(uint64_t n) {
  g_flops.fetch_add(n, std::memory_order_relaxed);
}
uint64_t flops_counted() {
  return g_flops.load(std::memory_order_relaxed);
}
void reset_flops() {
  g_flops.store(0, std::memory_order_relaxed);
}

}  // namespace laof::nn::kernels
