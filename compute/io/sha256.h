#pragma once
// SHA-256 (FIPS 180-4; test vectors of FIPS 180-2 appendix B in tests/service). Used to print a
// fingerprint of a job's final parameter buffer that anyone can recompute.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace laof::io {

class Sha256 {
 public:
  Sha256();
  void update(const void* data, size_t n);
  std::array<uint8_t, 32> finish();  // the object is spent afterwards

 private:
  void block(const uint8_t* p);
  std::array<uint32_t, 8> h_;
  std::array<uint8_t, 64> buf_{};
  size_t fill_ = 0;
  uint64_t bytes_ = 0;
};

std::string sha256_hex(const void* data, size_t n);
// SHA-256 of the floats' bytes as stored in memory (float32 little endian on x86-64).
std::string sha256_floats(const std::vector<float>& v);

}  // namespace laof::io
