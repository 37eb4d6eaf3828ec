#pragma once
// Internal to the safetensors header parser (safetensors_header.cpp), which is fuzzed and keeps
// its own JSON reading: one JSON string with its escapes.
#include <cstddef>
#include <string>
#include <string_view>

namespace laof::nn::safetensors_detail {

// Reads the JSON string whose opening quote is text[i]. On success returns "" with `out` the
// decoded bytes (escapes and surrogate pairs resolved) and i just past the closing quote;
// otherwise returns what is wrong ("unterminated string", "control character in a string",
// "bad escape in a string", "truncated \u escape", "bad hex digit in \u escape", "unpaired
// high/low surrogate in \u escape") with i at the fault. It does not check that the bytes of
// unescaped characters form valid UTF-8.
std::string read_json_string(std::string_view text, size_t& i, std::string& out);

}  // namespace laof::nn::safetensors_detail
