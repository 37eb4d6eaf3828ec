#pragma once
// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), as used by TFRecord / TensorBoard
// event files, and its masked form: ((crc >> 15) | (crc << 17)) + 0xa282ead8.
#include <cstddef>
#include <cstdint>

namespace laof::io {
uint32_t crc32c(const void* data, size_t n, uint32_t crc = 0);
inline uint32_t masked_crc32c(const void* data, size_t n) {
  const uint32_t c = crc32c(data, n);
  return ((c >> 15) | (c << 17)) + 0xa282ead8u;
}
}  // namespace laof::io
