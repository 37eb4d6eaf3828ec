#include "nn/safetensors.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <filesystem>
#include <limits>
#include <set>
#include <string>
#include <system_error>

namespace laof::nn {

static_assert(std::endian::native == std::endian::little,
              "safetensors data is little-endian; big-endian hosts would need byte swapping");

namespace {

constexpr uint64_t kMaxHeaderBytes = uint64_t{100} << 20;  // 100 MiB
constexpr const char* kMetadataKey = "__metadata__";

[[noreturn]] void fail(const std::string& file, const std::string& what) {
  throw std::runtime_error(file + ": " + what);
}

std::string errno_text(int err) {
  return std::error_code(err, std::generic_category()).message();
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

// ---------------------------------------------------------------------------------------------
// Writing

void append_json_string(std::string& out, std::string_view s) {
  static constexpr char kHex[] = "0123456789abcdef";
  out += '"';
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\b':
        out += "\\b";
        break;
      case '\f':
        out += "\\f";
        break;
      default:
        if (c < 0x20) {
          out += "\\u00";
          out += kHex[c >> 4];
          out += kHex[c & 15];
        } else {
          out += ch;
        }
    }
  }
  out += '"';
}

// Validates f and returns the padded JSON header (its length is a multiple of 8).
std::string build_header(const SafetensorsFile& f, const std::string& file) {
  std::string h = "{";
  bool first = true;
  if (!f.metadata.empty()) {
    h += "\"__metadata__\":{";
    bool first_kv = true;
    for (const auto& [k, v] : f.metadata) {
      if (!valid_utf8(k)) fail(file, "metadata key " + quote_name(k) + " is not valid UTF-8");
      if (!valid_utf8(v)) fail(file, "metadata value of " + quote_name(k) + " is not valid UTF-8");
      if (!first_kv) h += ',';
      first_kv = false;
      append_json_string(h, k);
      h += ':';
      append_json_string(h, v);
    }
    h += '}';
    first = false;
  }
  std::set<std::string_view> names;
  uint64_t offset = 0;
  for (const NamedTensor& t : f.tensors) {
    const std::string name = "tensor " + quote_name(t.name);
    if (t.name.empty()) fail(file, "a tensor has an empty name");
    if (t.name == kMetadataKey) fail(file, "a tensor may not be named __metadata__");
    if (!valid_utf8(t.name)) fail(file, name + ": name is not valid UTF-8");
    if (!names.insert(t.name).second) fail(file, "duplicate " + name);
    const size_t esize = dtype_size(t.dtype);
    if (esize == 0) fail(file, name + ": unsupported dtype " + quote_name(t.dtype));
    int64_t n = 0;
    try {
      n = safetensors_detail::checked_numel(t.shape);
    } catch (const std::exception& e) {
      fail(file, name + ": " + e.what());
    }
    uint64_t need = 0;
    const bool overflow = __builtin_mul_overflow(static_cast<uint64_t>(n), esize, &need);
    if (overflow || need != t.bytes.size()) {
      fail(file, name + " has " + std::to_string(t.bytes.size()) + " bytes but shape " +
                     shape_to_string(t.shape) + " of " + t.dtype + " needs " +
                     (overflow ? std::string("more than 2^64") : std::to_string(need)));
    }
    if (!first) h += ',';
    first = false;
    append_json_string(h, t.name);
    h += ":{\"dtype\":";
    append_json_string(h, t.dtype);
    h += ",\"shape\":[";
    for (size_t i = 0; i < t.shape.size(); ++i) {
      if (i > 0) h += ',';
      h += std::to_string(t.shape[i]);
    }
    h += "],\"data_offsets\":[";
    h += std::to_string(offset);
    h += ',';
    offset += t.bytes.size();
    h += std::to_string(offset);
    h += "]}";
  }
  h += '}';
  h.append((8 - h.size() % 8) % 8, ' ');
  if (h.size() > kMaxHeaderBytes) fail(file, "header would exceed the 100 MiB limit");
  return h;
}

std::array<uint8_t, 8> le_u64(uint64_t v) {
  std::array<uint8_t, 8> b{};
  for (int i = 0; i < 8; ++i) b[static_cast<size_t>(i)] = static_cast<uint8_t>(v >> (8 * i));
  return b;
}

// ---------------------------------------------------------------------------------------------
// Reading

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

  uint32_t parse_hex4() {
    if (s_.size() - i_ < 4) syntax("truncated \\u escape");
    uint32_t v = 0;
    for (int k = 0; k < 4; ++k) {
      const char c = s_[i_++];
      v <<= 4;
      if (c >= '0' && c <= '9')
        v |= static_cast<uint32_t>(c - '0');
      else if (c >= 'a' && c <= 'f')
        v |= static_cast<uint32_t>(c - 'a' + 10);
      else if (c >= 'A' && c <= 'F')
        v |= static_cast<uint32_t>(c - 'A' + 10);
      else
        syntax("bad hex digit in \\u escape");
    }
    return v;
  }

  std::string parse_string() {
    expect('"', "expected a string");
    std::string out;
    const size_t start = i_;
    for (;;) {
      if (i_ >= s_.size()) syntax("unterminated string");
      const auto c = static_cast<unsigned char>(s_[i_]);
      if (c == '"') {
        ++i_;
        break;
      }
      if (c < 0x20) syntax("control character in a string");
      if (c != '\\') {
        out += static_cast<char>(c);
        ++i_;
        continue;
      }
      ++i_;
      if (i_ >= s_.size()) syntax("unterminated string");
      const char e = s_[i_++];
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
          uint32_t cp = parse_hex4();
          if (cp >= 0xDC00 && cp <= 0xDFFF) syntax("unpaired low surrogate in \\u escape");
          if (cp >= 0xD800 && cp <= 0xDBFF) {
            if (s_.size() - i_ < 2 || s_[i_] != '\\' || s_[i_ + 1] != 'u') {
              syntax("unpaired high surrogate in \\u escape");
            }
            i_ += 2;
            const uint32_t lo = parse_hex4();
            if (lo < 0xDC00 || lo > 0xDFFF) syntax("unpaired high surrogate in \\u escape");
            cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
          }
          append_utf8(out, cp);
          break;
        }
        default:
          syntax("bad escape in a string");
      }
    }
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

// RAII file descriptor.
struct Fd {
  int fd = -1;
  explicit Fd(int f) : fd(f) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

// Reads exactly n bytes at offset; throws on error or early end of file.
void pread_all(int fd, uint8_t* dst, uint64_t n, uint64_t offset, const std::string& file) {
  while (n > 0) {
    const size_t chunk = static_cast<size_t>(std::min<uint64_t>(n, uint64_t{1} << 30));
    const ssize_t r = ::pread(fd, dst, chunk, static_cast<off_t>(offset));
    if (r < 0) {
      if (errno == EINTR) continue;
      fail(file, "read failed: " + errno_text(errno));
    }
    if (r == 0) fail(file, "unexpected end of file (file shrank while reading?)");
    dst += r;
    n -= static_cast<uint64_t>(r);
    offset += static_cast<uint64_t>(r);
  }
}

void write_all(int fd, const uint8_t* src, size_t n, const std::string& what) {
  while (n > 0) {
    const size_t chunk = std::min<size_t>(n, size_t{1} << 30);
    const ssize_t r = ::write(fd, src, chunk);
    if (r < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(what + ": write failed: " + errno_text(errno));
    }
    src += r;
    n -= static_cast<size_t>(r);
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Public API

int64_t NamedTensor::numel() const {
  return safetensors_detail::checked_numel(shape);
}

const NamedTensor* SafetensorsFile::find(const std::string& name) const {
  for (const NamedTensor& t : tensors) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

const NamedTensor& SafetensorsFile::at(const std::string& name) const {
  if (const NamedTensor* t = find(name)) return *t;
  throw std::out_of_range("safetensors: no tensor named " + quote_name(name));
}

size_t dtype_size(std::string_view dtype) {
  if (dtype == "F32" || dtype == "I32") return 4;
  if (dtype == "F64" || dtype == "I64" || dtype == "U64") return 8;
  if (dtype == "U8") return 1;
  return 0;
}

std::string shape_to_string(std::span<const int64_t> shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += ',';
    s += std::to_string(shape[i]);
  }
  return s + "]";
}

namespace safetensors_detail {
int64_t checked_numel(std::span<const int64_t> shape) {
  bool zero = false;
  for (const int64_t d : shape) {
    if (d < 0) throw std::invalid_argument("negative dimension in shape " + shape_to_string(shape));
    if (d == 0) zero = true;
  }
  if (zero) return 0;
  int64_t n = 1;
  for (const int64_t d : shape) {
    if (n > std::numeric_limits<int64_t>::max() / d) {
      throw std::invalid_argument("shape " + shape_to_string(shape) + " has too many elements");
    }
    n *= d;
  }
  return n;
}

void check_tensor(const NamedTensor& t, const char* dtype, const std::vector<int64_t>& shape) {
  const std::string tn = "tensor " + quote_name(t.name);
  if (t.dtype != dtype) {
    throw std::runtime_error(tn + " has dtype " + quote_name(t.dtype) + ", expected " + dtype);
  }
  if (t.shape != shape) {
    throw std::runtime_error(tn + " has shape " + shape_to_string(t.shape) + ", expected " +
                             shape_to_string(shape));
  }
  const auto n = static_cast<uint64_t>(checked_numel(shape));
  if (t.bytes.size() != n * dtype_size(dtype)) {
    throw std::runtime_error(tn + " has " + std::to_string(t.bytes.size()) + " bytes, expected " +
                             std::to_string(n * dtype_size(dtype)));
  }
}
}  // namespace safetensors_detail

std::vector<uint8_t> encode_safetensors(const SafetensorsFile& f, const std::string& name) {
  const std::string header = build_header(f, name);
  size_t total = 8 + header.size();
  for (const NamedTensor& t : f.tensors) total += t.bytes.size();
  std::vector<uint8_t> out;
  out.reserve(total);
  const auto len = le_u64(header.size());
  out.insert(out.end(), len.begin(), len.end());
  out.insert(out.end(), header.begin(), header.end());
  for (const NamedTensor& t : f.tensors) out.insert(out.end(), t.bytes.begin(), t.bytes.end());
  return out;
}

SafetensorsFile decode_safetensors(std::span<const uint8_t> data, const std::string& name) {
  if (data.size() < 8) {
    fail(name, "too short for a safetensors file (" + std::to_string(data.size()) + " bytes)");
  }
  const uint64_t n = check_header_length(read_le_u64(data.data()), data.size(), name);
  const std::string_view text(reinterpret_cast<const char*>(data.data() + 8),
                              static_cast<size_t>(n));
  const uint64_t buffer_size = data.size() - 8 - n;
  Header h = parse_header(text, buffer_size, name);
  SafetensorsFile f;
  f.metadata = std::move(h.metadata);
  f.tensors.reserve(h.entries.size());
  const uint8_t* buffer = data.data() + 8 + n;
  for (Entry& e : h.entries) {
    NamedTensor t;
    t.name = std::move(e.name);
    t.dtype = std::move(e.dtype);
    t.shape = std::move(e.shape);
    t.bytes.assign(buffer + e.begin, buffer + e.end);
    f.tensors.push_back(std::move(t));
  }
  return f;
}

SafetensorsFile read_safetensors(const std::string& path) {
  // O_NONBLOCK so that opening a FIFO cannot hang; it has no effect on regular files.
  Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK));
  if (fd.fd < 0) fail(path, "cannot open: " + errno_text(errno));
  struct stat st {};
  if (::fstat(fd.fd, &st) != 0) fail(path, "cannot stat: " + errno_text(errno));
  if (!S_ISREG(st.st_mode)) fail(path, "not a regular file");
  const auto total = static_cast<uint64_t>(st.st_size);
  if (total < 8) {
    fail(path, "too short for a safetensors file (" + std::to_string(total) + " bytes)");
  }
  uint8_t len[8];
  pread_all(fd.fd, len, 8, 0, path);
  const uint64_t n = check_header_length(read_le_u64(len), total, path);
  std::string text(static_cast<size_t>(n), '\0');
  pread_all(fd.fd, reinterpret_cast<uint8_t*>(text.data()), n, 8, path);
  const uint64_t buffer_size = total - 8 - n;
  Header h = parse_header(text, buffer_size, path);
  // All sizes are now known to lie within the file, so the allocations below are bounded by it.
  SafetensorsFile f;
  f.metadata = std::move(h.metadata);
  f.tensors.reserve(h.entries.size());
  for (Entry& e : h.entries) {
    NamedTensor t;
    t.name = std::move(e.name);
    t.dtype = std::move(e.dtype);
    t.shape = std::move(e.shape);
    t.bytes.resize(static_cast<size_t>(e.end - e.begin));
    pread_all(fd.fd, t.bytes.data(), t.bytes.size(), 8 + n + e.begin, path);
    f.tensors.push_back(std::move(t));
  }
  return f;
}

void write_safetensors(const std::string& path, const SafetensorsFile& f) {
  const std::string header = build_header(f, path);  // validates before touching the disk
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";

  int raw = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (raw < 0) fail(path, "cannot create temporary file " + tmp + ": " + errno_text(errno));
  try {
    Fd fd(raw);
    raw = -1;
    const auto len = le_u64(header.size());
    write_all(fd.fd, len.data(), len.size(), path);
    write_all(fd.fd, reinterpret_cast<const uint8_t*>(header.data()), header.size(), path);
    for (const NamedTensor& t : f.tensors) write_all(fd.fd, t.bytes.data(), t.bytes.size(), path);
    if (::fsync(fd.fd) != 0) fail(path, "fsync failed: " + errno_text(errno));
    const int c = ::close(fd.fd);
    fd.fd = -1;
    if (c != 0) fail(path, "close failed: " + errno_text(errno));
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
      fail(path, "cannot rename " + tmp + " over it: " + errno_text(errno));
    }
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
  Fd dfd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (dfd.fd < 0)
    fail(path, "written, but cannot open its directory to fsync: " + errno_text(errno));
  if (::fsync(dfd.fd) != 0 && errno != EINVAL) {
    fail(path, "written, but fsync of its directory failed: " + errno_text(errno));
  }
}

}  // namespace laof::nn
