#pragma once
// Internal to compute/nn/safetensors.cpp: the header's text helpers (quoting hostile names for
// error messages, UTF-8 checks) and the parser of the JSON header with its validation against
// the data buffer. The file format and the public API are in safetensors.h.
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace laof::nn::safetensors_detail {

inline constexpr uint64_t kMaxHeaderBytes = uint64_t{100} << 20;  // 100 MiB
inline constexpr const char* kMetadataKey = "__metadata__";

[[noreturn]] void fail(const std::string& file, const std::string& what);
// Quotes a name for an error message, escaping anything unprintable.
std::string quote_name(std::string_view s);
std::string range_to_string(uint64_t begin, uint64_t end);
// True when s is well-formed UTF-8 (no overlong forms, no surrogates, <= U+10FFFF).
bool valid_utf8(std::string_view s);

struct Entry {
  std::string name;
  std::string dtype;
  std::vector<int64_t> shape;
  uint64_t begin = 0, end = 0;
};

struct Header {
  std::map<std::string, std::string> metadata;
  std::vector<Entry> entries;  // sorted by data offsets, validated against the buffer size
};

uint64_t read_le_u64(const uint8_t* p);
// Checks the header length against the total size; returns it.
uint64_t check_header_length(uint64_t n, uint64_t total, const std::string& file);
// Parses the header text and checks every entry against the buffer: tensors sorted by offset,
// tiling [0, buffer_size) exactly.
Header parse_header(std::string_view text, uint64_t buffer_size, const std::string& file);

}  // namespace laof::nn::safetensors_detail
