#include "io/sha256.h"

#include <openssl/evp.h>

#include <stdexcept>
#include <string>

namespace laof::io {
namespace {
[[noreturn]] void evp_failed(const char* call) {
  throw std::runtime_error(std::string("SHA-256: OpenSSL ") + call + " failed");
}
}  // namespace

void Sha256::CtxFree::operator()(evp_md_ctx_st* c) const {
  EVP_MD_CTX_free(c);
}

Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) {
  if (!ctx_) evp_failed("EVP_MD_CTX_new");
  if (EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr) != 1) evp_failed("EVP_DigestInit_ex");
}

void Sha256::update(const void* data, size_t n) {
  if (n == 0) return;
  if (EVP_DigestUpdate(ctx_.get(), data, n) != 1) evp_failed("EVP_DigestUpdate");
}

std::array<uint8_t, 32> Sha256::finish() {
  std::array<uint8_t, 32> out{};
  unsigned int len = 0;
  if (EVP_DigestFinal_ex(ctx_.get(), out.data(), &len) != 1 || len != out.size())
    evp_failed("EVP_DigestFinal_ex");
  return out;
}

std::string sha256_hex(const void* data, size_t n) {
  Sha256 s;
  s.update(data, n);
  const auto d = s.finish();
  static constexpr char kHex[] = "0123456789abcdef";
  std::string r;
  r.reserve(2 * d.size());
  for (uint8_t b : d) {
    r += kHex[b >> 4];
    r += kHex[b & 15];
  }
  return r;
}

std::string sha256_floats(const std::vector<float>& v) {
  return sha256_hex(v.data(), v.size() * sizeof(float));
}

}  // namespace laof::io
