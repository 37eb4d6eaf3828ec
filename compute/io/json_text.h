#pragma once
// JSON string primitives shared by every JSON reader and writer in compute/ (dataset
// manifests: data/json.h; safetensors headers: nn/safetensors_header.h; run logs:
// io/run_log.h), so that all of them escape and unescape the same way.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace laof::io {

// Appends s as a JSON string: quotes; '"', '\\', \n \r \t \b \f escaped; other bytes below
// 0x20 as \u00XX; everything else (UTF-8 included) as it is.
void append_json_string(std::string& out, std::string_view s);

// Appends code point cp (<= U+10FFFF) as UTF-8.
void append_utf8(std::string& out, uint32_t cp);

// Reads the JSON string whose opening quote is text[i]. On success returns "" with `out` the
// decoded bytes (escapes and surrogate pairs resolved) and i just past the closing quote;
// otherwise returns what is wrong ("unterminated string", "control character in a string",
// "bad escape in a string", "truncated \u escape", "bad hex digit in \u escape", "unpaired
// high/low surrogate in \u escape") with i at the fault. It does not check that the bytes of
// unescaped characters form valid UTF-8.
std::string read_json_string(std::string_view text, size_t& i, std::string& out);

}  // namespace laof::io
