#include "nn/safetensors_header.h"

#include <algorithm>
#include <limits>
#include <set>
#include <stdexcept>

#include "nn/safetensors.h"  // dtype_size, shape_to_string
#include "nn/safetensors_string.h"

namespace laof::nn::safetensors_detail {

[[noreturn]] void fail(const std::string& file, const std::string& what) {
  throw std::runtime_error(file + ": " + what);
}

// Quotes a name for an error message, escaping anything unprintable so hostile names cannot
// garble the message.
std::string quote_name(std::string_view s) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out = "'";
  const size_t limit = 200;
  for (size_t i = 0; i < s.size() && i < limit; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x20 || c == 0x7f || c == '\\' || c == '\'') {
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    } else {
      out += static_cast<char>(c);
    }
  }
  if (s.size() > limit) out += "...";
  out += "'";
  return out;
}

std::string range_to_string(uint64_t begin, uint64_t end) {
  return "[" + std::to_string(begin) + "," + std::to_string(end) + ")";
}

// True when s is well-formed UTF-8 (no overlong forms, no surrogates, <= U+10FFFF).
bool valid_utf8(std::string_view s) {
  size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x80) {
      ++i;
      continue;
    }
    size_t len = 0;
    uint32_t cp = 0, min = 0;
    if ((c & 0xE0) == 0xC0) {
      len = 2, cp = c & 0x1F, min = 0x80;
    } else if ((c & 0xF0) == 0xE0) {
      len = 3, cp = c & 0x0F, min = 0x800;
    } else if ((c & 0xF8) == 0xF0) {
      len = 4, cp = c & 0x07, min = 0x10000;
    } else {
      return false;
    }
    if (s.size() - i < len) return false;
    for (size_t k = 1; k < len; ++k) {
      const auto cc = static_cast<unsigned char>(s[i + k]);
      if ((cc & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (cc & 0x3F);
    }
    if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return false;
    i += len;
  }
  return true;
}

namespace {

// A parser for exactly the safetensors header grammar (no recursion, so no depth problems).
class HeaderParser {
 public:
  HeaderParser(std::string_view text, const std::string& file) : s_(text), file_(file) {}

  Header parse() {
    Header h;
    std::set<std::string> names;
    bool have_metadata = false;
    skip_ws();
    expect('{', "the header must be a JSON object");
    skip_ws();
    if (peek() == '}') {
      ++i_;
    } else {
      for (;;) {
        skip_ws();
        std::string key = parse_string();
        skip_ws();
        expect(':', "expected ':' after a key");
        skip_ws();
        if (key == kMetadataKey) {
          if (have_metadata) fail(file_, "duplicate __metadata__");
          have_metadata = true;
          parse_metadata(h.metadata);
        } else {
          if (key.empty()) fail(file_, "a tensor has an empty name");
          if (!names.insert(key).second) fail(file_, "duplicate tensor " + quote_name(key));
          h.entries.push_back(parse_tensor(std::move(key)));
        }
        skip_ws();
        if (peek() == ',') {
          ++i_;
          continue;
        }
        expect('}', "expected ',' or '}' in the header object");
        break;
      }
    }
    skip_ws();
    if (i_ != s_.size()) syntax("unexpected data after the header object");
    return h;
  }

 private:
  [[noreturn]] void syntax(const std::string& what) const {
    fail(file_, "invalid JSON header at byte " + std::to_string(i_) + ": " + what);
  }
  int peek() const { return i_ < s_.size() ? static_cast<unsigned char>(s_[i_]) : -1; }
  void skip_ws() {
    while (i_ < s_.size() &&
           (s_[i_] == ' ' || s_[i_] == '\t' || s_[i_] == '\n' || s_[i_] == '\r')) {
      ++i_;
    }
  }
  void expect(char c, const char* what) {
    if (peek() != static_cast<unsigned char>(c)) {
      syntax(i_ >= s_.size() ? std::string(what) + " (header ends)" : std::string(what));
    }
    ++i_;
  }

  std::string parse_string() {
    if (peek() != '"')
      syntax(i_ >= s_.size() ? "expected a string (header ends)" : "expected a string");
    const size_t start = i_ + 1;
    std::string out;
    if (auto e = read_json_string(s_, i_, out); !e.empty()) syntax(e);
    if (!valid_utf8(out)) {
      i_ = start;
      syntax("string is not valid UTF-8");
    }
    return out;
  }

  // A non-negative JSON integer (no sign, fraction or exponent) that fits in `max`.
  uint64_t parse_uint(const std::string& what, uint64_t max) {
    const int c0 = peek();
    if (c0 == '-') syntax(what + " must not be negative");
    if (c0 < '0' || c0 > '9') syntax("expected an integer for " + what);
    uint64_t v = 0;
    const size_t start = i_;
    while (peek() >= '0' && peek() <= '9') {
      const auto d = static_cast<uint64_t>(s_[i_] - '0');
      if (v > (max - d) / 10) syntax(what + " is too large");
      v = v * 10 + d;
      ++i_;
    }
    if (s_[start] == '0' && i_ - start > 1) syntax("leading zero in an integer");
    const int c = peek();
    if (c == '.' || c == 'e' || c == 'E') syntax(what + " must be an integer");
    return v;
  }

  void parse_metadata(std::map<std::string, std::string>& md) {
    expect('{', "__metadata__ must be an object");
    skip_ws();
    if (peek() == '}') {
      ++i_;
      return;
    }
    for (;;) {
      skip_ws();
      std::string k = parse_string();
      skip_ws();
      expect(':', "expected ':' after a key");
      skip_ws();
      if (peek() != '"') syntax("__metadata__ value of " + quote_name(k) + " must be a string");
      std::string v = parse_string();
      if (md.count(k) != 0) fail(file_, "duplicate __metadata__ key " + quote_name(k));
      md.emplace(std::move(k), std::move(v));
      skip_ws();
      if (peek() == ',') {
        ++i_;
        continue;
      }
      expect('}', "expected ',' or '}' in __metadata__");
      return;
    }
  }

  Entry parse_tensor(std::string name) {
    Entry e;
    e.name = std::move(name);
    const std::string tn = "tensor " + quote_name(e.name);
    bool have_dtype = false, have_shape = false, have_offsets = false;
    expect('{', (tn + " must be an object").c_str());
    skip_ws();
    if (peek() == '}') syntax(tn + " has no dtype, shape or data_offsets");
    for (;;) {
      skip_ws();
      const std::string field = parse_string();
      skip_ws();
      expect(':', "expected ':' after a key");
      skip_ws();
      if (field == "dtype") {
        if (have_dtype) fail(file_, tn + ": duplicate field dtype");
        have_dtype = true;
        if (peek() != '"') syntax(tn + ": dtype must be a string");
        e.dtype = parse_string();
        if (dtype_size(e.dtype) == 0)
          fail(file_, tn + ": unsupported dtype " + quote_name(e.dtype));
      } else if (field == "shape") {
        if (have_shape) fail(file_, tn + ": duplicate field shape");
        have_shape = true;
        expect('[', (tn + ": shape must be an array").c_str());
        skip_ws();
        if (peek() == ']') {
          ++i_;
        } else {
          for (;;) {
            skip_ws();
            e.shape.push_back(static_cast<int64_t>(
                parse_uint(tn + " shape dimension", std::numeric_limits<int64_t>::max())));
            skip_ws();
            if (peek() == ',') {
              ++i_;
              continue;
            }
            expect(']', "expected ',' or ']' in shape");
            break;
          }
        }
      } else if (field == "data_offsets") {
        if (have_offsets) fail(file_, tn + ": duplicate field data_offsets");
        have_offsets = true;
        expect('[', (tn + ": data_offsets must be an array of two integers").c_str());
        skip_ws();
        e.begin = parse_uint(tn + " data_offsets", std::numeric_limits<uint64_t>::max());
        skip_ws();
        expect(',', (tn + ": data_offsets must be an array of two integers").c_str());
        skip_ws();
        e.end = parse_uint(tn + " data_offsets", std::numeric_limits<uint64_t>::max());
        skip_ws();
        expect(']', (tn + ": data_offsets must be an array of two integers").c_str());
      } else {
        fail(file_, tn + ": unknown field " + quote_name(field));
      }
      skip_ws();
      if (peek() == ',') {
        ++i_;
        continue;
      }
      expect('}', ("expected ',' or '}' in " + tn).c_str());
      break;
    }
    if (!have_dtype) fail(file_, tn + " has no dtype");
    if (!have_shape) fail(file_, tn + " has no shape");
    if (!have_offsets) fail(file_, tn + " has no data_offsets");
    return e;
  }

  std::string_view s_;
  const std::string& file_;
  size_t i_ = 0;
};

// Checks every entry against its dtype/shape and the buffer, then sorts by offset and checks
// that the tensors tile [0, buffer_size) exactly.
void validate_entries(std::vector<Entry>& entries, uint64_t buffer_size, const std::string& file) {
  for (const Entry& e : entries) {
    const std::string tn = "tensor " + quote_name(e.name);
    if (e.begin > e.end) {
      fail(file,
           tn + " data_offsets " + range_to_string(e.begin, e.end) + " end before they begin");
    }
    if (e.end > buffer_size) {
      fail(file, tn + " data_offsets " + range_to_string(e.begin, e.end) +
                     " extend past the data buffer (" + std::to_string(buffer_size) + " bytes)");
    }
    // dtype size * prod(shape), overflow checked (a 0 dimension makes it 0 whatever the rest).
    bool overflow = false;
    uint64_t nbytes = dtype_size(e.dtype);
    if (std::find(e.shape.begin(), e.shape.end(), 0) != e.shape.end()) {
      nbytes = 0;
    } else {
      for (const int64_t d : e.shape) {
        if (__builtin_mul_overflow(nbytes, static_cast<uint64_t>(d), &nbytes)) {
          overflow = true;
          break;
        }
      }
    }
    if (overflow || nbytes != e.end - e.begin) {
      fail(file, tn + " data_offsets " + range_to_string(e.begin, e.end) + " do not match shape " +
                     shape_to_string(e.shape) + " of " + e.dtype + " (" +
                     (overflow ? std::string("more than 2^64") : std::to_string(nbytes)) +
                     " bytes)");
    }
  }
  std::stable_sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
  });
  uint64_t pos = 0;
  const Entry* prev = nullptr;
  for (const Entry& e : entries) {
    if (e.begin < pos) {
      fail(file, "tensor " + quote_name(e.name) + " data_offsets " +
                     range_to_string(e.begin, e.end) + " overlap tensor " + quote_name(prev->name) +
                     " data_offsets " + range_to_string(prev->begin, prev->end));
    }
    if (e.begin > pos) {
      fail(file, "gap in the data buffer: bytes " + range_to_string(pos, e.begin) +
                     " belong to no tensor (before tensor " + quote_name(e.name) + ")");
    }
    pos = e.end;
    prev = &e;
  }
  if (pos != buffer_size) {
    fail(file, "the data buffer has " + std::to_string(buffer_size) +
                   " bytes but the tensors end at " + std::to_string(pos));
  }
}

}  // namespace

uint64_t read_le_u64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

// Checks the header length against the total size; returns it.
uint64_t check_header_length(uint64_t n, uint64_t total, const std::string& file) {
  if (n == 0) fail(file, "header length is 0");
  if (n > kMaxHeaderBytes) {
    fail(file, "header length " + std::to_string(n) + " exceeds the limit of " +
                   std::to_string(kMaxHeaderBytes) + " bytes");
  }
  if (n > total - 8) {
    fail(file, "header length " + std::to_string(n) + " exceeds the file size (" +
                   std::to_string(total) + " bytes, truncated?)");
  }
  return n;
}

Header parse_header(std::string_view text, uint64_t buffer_size, const std::string& file) {
  Header h = HeaderParser(text, file).parse();
  validate_entries(h.entries, buffer_size, file);
  return h;
}

}  // namespace laof::nn::safetensors_detail
