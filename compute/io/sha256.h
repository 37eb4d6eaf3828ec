#pragma once
// SHA-256 (FIPS 180-4) through OpenSSL's EVP digest interface; known-answer tests (FIPS 180-2
// appendix B) in tests/io/test_sha256.cpp. Used to print a fingerprint of a job's final
// parameter buffer that anyone can recompute.
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

struct evp_md_ctx_st;  // OpenSSL's EVP_MD_CTX

namespace laof::io {

class Sha256 {
 public:
  Sha256();  // throws std::runtime_error when OpenSSL cannot start a digest
  void update(const void* data, size_t n);
  std::array<uint8_t, 32> finish();  // the object is spent afterwards

 private:
  struct CtxFree {
    void operator()(evp_md_ctx_st* c) const;
  };
  std::unique_ptr<evp_md_ctx_st, CtxFree> ctx_;
};

std::string sha256_hex(const void* data, size_t n);
// SHA-256 of the floats' bytes as stored in memory (float32 little endian on x86-64).
std::string sha256_floats(const std::vector<float>& v);

}  // namespace laof::io
