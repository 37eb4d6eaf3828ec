#include "nn/safetensors_string.h"

#include <cstdint>

namespace laof::nn::safetensors_detail {

namespace {

// Appends code point cp (<= U+10FFFF) as UTF-8.
void append_utf8(std::string& out, uint32_t cp) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xC0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    out += static_cast<char>(0xE0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (cp >> 18));
    out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  }
}

// Four hex digits at text[i]; "" or what is wrong.
std::string hex4(std::string_view text, size_t& i, uint32_t& v) {
  if (text.size() - i < 4) return "truncated \\u escape";
  v = 0;
  for (int k = 0; k < 4; ++k) {
    const char c = text[i];
    v <<= 4;
    if (c >= '0' && c <= '9')
      v |= static_cast<uint32_t>(c - '0');
    else if (c >= 'a' && c <= 'f')
      v |= static_cast<uint32_t>(c - 'a' + 10);
    else if (c >= 'A' && c <= 'F')
      v |= static_cast<uint32_t>(c - 'A' + 10);
    else
      return "bad hex digit in \\u escape";
    ++i;
  }
  return "";
}

}  // namespace

std::string read_json_string(std::string_view text, size_t& i, std::string& out) {
  if (i >= text.size() || text[i] != '"') return "expected a string";
  ++i;
  for (;;) {
    if (i >= text.size()) return "unterminated string";
    const auto c = static_cast<unsigned char>(text[i]);
    if (c == '"') {
      ++i;
      return "";
    }
    if (c < 0x20) return "control character in a string";
    ++i;
    if (c != '\\') {
      out += static_cast<char>(c);
      continue;
    }
    if (i >= text.size()) return "unterminated string";
    const char e = text[i++];
    switch (e) {
      case '"':
        out += '"';
        break;
      case '\\':
        out += '\\';
        break;
      case '/':
        out += '/';
        break;
      case 'b':
        out += '\b';
        break;
      case 'f':
        out += '\f';
        break;
      case 'n':
        out += '\n';
        break;
      case 'r':
        out += '\r';
        break;
      case 't':
        out += '\t';
        break;
      case 'u': {
        uint32_t cp = 0;
        if (auto err = hex4(text, i, cp); !err.empty()) return err;
        if (cp >= 0xDC00 && cp <= 0xDFFF) return "unpaired low surrogate in \\u escape";
        if (cp >= 0xD800 && cp <= 0xDBFF) {
          if (text.size() - i < 2 || text[i] != '\\' || text[i + 1] != 'u')
            return "unpaired high surrogate in \\u escape";
          i += 2;
          uint32_t lo = 0;
          if (auto err = hex4(text, i, lo); !err.empty()) return err;
          if (lo < 0xDC00 || lo > 0xDFFF) return "unpaired high surrogate in \\u escape";
          cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
        }
        append_utf8(out, cp);
        break;
      }
      default:
        --i;
        return "bad escape in a string";
    }
  }
}

}  // namespace laof::nn::safetensors_detail
