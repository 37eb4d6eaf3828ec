#include "data/json.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace laof::data {

Json Json::boolean(bool b) {
  Json j;
  j.type_ = Type::kBool;
  j.b_ = b;
  return j;
}

Json Json::number(double v) {
  if (!std::isfinite(v)) throw std::invalid_argument("JSON: numbers must be finite");
  Json j;
  j.type_ = Type::kNumber;
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  j.s_ = buf;
  return j;
}

Json Json::number(int64_t v) {
  Json j;
  j.type_ = Type::kNumber;
  j.s_ = std::to_string(v);
  return j;
}

Json Json::number(uint64_t v) {
  Json j;
  j.type_ = Type::kNumber;
  j.s_ = std::to_string(v);
  return j;
}

Json Json::number_text(std::string text) {
  Json j;
  j.type_ = Type::kNumber;
  j.s_ = std::move(text);
  return j;
}

Json Json::string(std::string s) {
  Json j;
  j.type_ = Type::kString;
  j.s_ = std::move(s);
  return j;
}

Json Json::array() {
  Json j;
  j.type_ = Type::kArray;
  return j;
}

Json Json::object() {
  Json j;
  j.type_ = Type::kObject;
  return j;
}

namespace {
[[noreturn]] void type_error(const std::string& what, const char* want) {
  throw std::runtime_error("JSON: " + what + " is not " + want);
}
}  // namespace

bool Json::as_bool(const std::string& what) const {
  if (type_ != Type::kBool) type_error(what, "a boolean");
  return b_;
}

double Json::as_double(const std::string& what) const {
  if (type_ != Type::kNumber) type_error(what, "a number");
  return std::strtod(s_.c_str(), nullptr);
}

int64_t Json::as_i64(const std::string& what) const {
  if (type_ != Type::kNumber) type_error(what, "a number");
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(s_.c_str(), &end, 10);
  if (errno != 0 || end == nullptr || *end != '\0') type_error(what, "a 64-bit integer");
  return v;
}

uint64_t Json::as_u64(const std::string& what) const {
  if (type_ != Type::kNumber || s_.empty() || s_[0] == '-') type_error(what, "an unsigned integer");
  errno = 0;
  char* end = nullptr;
  const unsigned long long v = std::strtoull(s_.c_str(), &end, 10);
  if (errno != 0 || end == nullptr || *end != '\0') type_error(what, "an unsigned 64-bit integer");
  return v;
}

const std::string& Json::as_string(const std::string& what) const {
  if (type_ != Type::kString) type_error(what, "a string");
  return s_;
}

void Json::push(Json v) {
  if (type_ != Type::kArray) throw std::logic_error("JSON: push() on a non-array");
  items_.emplace_back(std::string(), std::move(v));
}

void Json::set(const std::string& key, Json v) {
  if (type_ != Type::kObject) throw std::logic_error("JSON: set() on a non-object");
  for (auto& [k, val] : items_)
    if (k == key) {
      val = std::move(v);
      return;
    }
  items_.emplace_back(key, std::move(v));
}

const Json* Json::find(const std::string& key) const {
  if (type_ != Type::kObject) return nullptr;
  for (const auto& [k, v] : items_)
    if (k == key) return &v;
  return nullptr;
}

const Json& Json::at(const std::string& key, const std::string& what) const {
  if (type_ != Type::kObject) type_error(what, "an object");
  const Json* v = find(key);
  if (v == nullptr) throw std::runtime_error("JSON: " + what + " has no member '" + key + "'");
  return *v;
}

// ---------------------------------------------------------------- parser

namespace {

class Parser {
 public:
  explicit Parser(std::string_view t) : t_(t) {}

  Json document() {
    Json v = value(0);
    ws();
    if (i_ != t_.size()) error("trailing characters");
    return v;
  }

 private:
  [[noreturn]] void error(const std::string& what) const {
    size_t line = 1, col = 1;
    for (size_t k = 0; k < i_ && k < t_.size(); ++k) {
      if (t_[k] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    throw std::runtime_error("JSON: " + what + " at line " + std::to_string(line) + ", column " +
                             std::to_string(col));
  }

  void ws() {
    while (i_ < t_.size() && (t_[i_] == ' ' || t_[i_] == '\t' || t_[i_] == '\n' || t_[i_] == '\r'))
      ++i_;
  }

  bool literal(std::string_view w) {
    if (t_.substr(i_, w.size()) != w) return false;
    i_ += w.size();
    return true;
  }

  Json value(int depth) {
    if (depth > 64) error("nesting too deep");
    ws();
    if (i_ >= t_.size()) error("unexpected end");
    const char c = t_[i_];
    if (c == '{') return object(depth);
    if (c == '[') return array(depth);
    if (c == '"') return Json::string(string());
    if (literal("true")) return Json::boolean(true);
    if (literal("false")) return Json::boolean(false);
    if (literal("null")) return Json::null();
    if (c == '-' || (c >= '0' && c <= '9')) return number();
    error(std::string("unexpected character '") + c + "'");
  }

  Json object(int depth) {
    ++i_;
    Json o = Json::object();
    ws();
    if (i_ < t_.size() && t_[i_] == '}') {
      ++i_;
      return o;
    }
    for (;;) {
      ws();
      if (i_ >= t_.size() || t_[i_] != '"') error("expected a member name");
      std::string k = string();
      ws();
      if (i_ >= t_.size() || t_[i_] != ':') error("expected ':'");
      ++i_;
      o.set(k, value(depth + 1));
      ws();
      if (i_ < t_.size() && t_[i_] == ',') {
        ++i_;
        continue;
      }
      if (i_ < t_.size() && t_[i_] == '}') {
        ++i_;
        return o;
      }
      error("expected ',' or '}'");
    }
  }

  Json array(int depth) {
    ++i_;
    Json a = Json::array();
    ws();
    if (i_ < t_.size() && t_[i_] == ']') {
      ++i_;
      return a;
    }
    for (;;) {
      a.push(value(depth + 1));
      ws();
      if (i_ < t_.size() && t_[i_] == ',') {
        ++i_;
        continue;
      }
      if (i_ < t_.size() && t_[i_] == ']') {
        ++i_;
        return a;
      }
      error("expected ',' or ']'");
    }
  }

  Json number() {
    const size_t s = i_;
    if (t_[i_] == '-') ++i_;
    auto digits = [&]() {
      const size_t d = i_;
      while (i_ < t_.size() && t_[i_] >= '0' && t_[i_] <= '9') ++i_;
      return i_ - d;
    };
    if (i_ < t_.size() && t_[i_] == '0') {
      ++i_;
    } else if (digits() == 0) {
      error("bad number");
    }
    if (i_ < t_.size() && t_[i_] == '.') {
      ++i_;
      if (digits() == 0) error("bad number");
    }
    if (i_ < t_.size() && (t_[i_] == 'e' || t_[i_] == 'E')) {
      ++i_;
      if (i_ < t_.size() && (t_[i_] == '+' || t_[i_] == '-')) ++i_;
      if (digits() == 0) error("bad number");
    }
    return Json::number_text(std::string(t_.substr(s, i_ - s)));
  }

  static void utf8(std::string& out, uint32_t cp) {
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

  uint32_t hex4() {
    if (i_ + 4 > t_.size()) error("bad \\u escape");
    uint32_t v = 0;
    for (int k = 0; k < 4; ++k) {
      const char c = t_[i_++];
      v <<= 4;
      if (c >= '0' && c <= '9')
        v |= static_cast<uint32_t>(c - '0');
      else if (c >= 'a' && c <= 'f')
        v |= static_cast<uint32_t>(c - 'a' + 10);
      else if (c >= 'A' && c <= 'F')
        v |= static_cast<uint32_t>(c - 'A' + 10);
      else
        error("bad \\u escape");
    }
    return v;
  }

  std::string string() {
    ++i_;  // opening quote
    std::string out;
    for (;;) {
      if (i_ >= t_.size()) error("unterminated string");
      const char c = t_[i_++];
      if (c == '"') return out;
      if (static_cast<unsigned char>(c) < 0x20) error("control character in string");
      if (c != '\\') {
        out += c;
        continue;
      }
      if (i_ >= t_.size()) error("unterminated string");
      const char e = t_[i_++];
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
          uint32_t cp = hex4();
          if (cp >= 0xD800 && cp < 0xDC00) {
            if (!literal("\\u")) error("lone surrogate");
            const uint32_t lo = hex4();
            if (lo < 0xDC00 || lo >= 0xE000) error("bad surrogate pair");
            cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
          } else if (cp >= 0xDC00 && cp < 0xE000) {
            error("lone surrogate");
          }
          utf8(out, cp);
          break;
        }
        default:
          error("bad escape");
      }
    }
  }

  std::string_view t_;
  size_t i_ = 0;
};

}  // namespace

Json Json::parse(std::string_view text) {
  return Parser(text).document();
}

// ---------------------------------------------------------------- writer

namespace {

void escape(std::string& out, const std::string& s) {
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
      default:
        if (c < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += ch;
        }
    }
  }
  out += '"';
}

}  // namespace

void Json::dump_to(std::string& out, int indent, int depth) const {
  auto newline = [&](int d) {
    if (indent < 0) return;
    out += '\n';
    out.append(static_cast<size_t>(indent * d), ' ');
  };
  switch (type_) {
    case Type::kNull:
      out += "null";
      break;
    case Type::kBool:
      out += b_ ? "true" : "false";
      break;
    case Type::kNumber:
      out += s_;
      break;
    case Type::kString:
      escape(out, s_);
      break;
    case Type::kArray:
    case Type::kObject: {
      const bool obj = type_ == Type::kObject;
      out += obj ? '{' : '[';
      if (items_.empty()) {
        out += obj ? '}' : ']';
        break;
      }
      // Arrays of scalars stay on one line.
      bool flat = !obj;
      for (const auto& it : items_) flat &= !(it.second.is_array() || it.second.is_object());
      for (size_t i = 0; i < items_.size(); ++i) {
        if (i) out += flat && indent >= 0 ? ", " : ",";
        if (!flat) newline(depth + 1);
        if (obj) {
          escape(out, items_[i].first);
          out += indent >= 0 ? ": " : ":";
        }
        items_[i].second.dump_to(out, indent, depth + 1);
      }
      if (!flat) newline(depth);
      out += obj ? '}' : ']';
      break;
    }
  }
}

std::string Json::dump(int indent) const {
  std::string out;
  dump_to(out, indent, 0);
  return out;
}

}  // namespace laof::data
