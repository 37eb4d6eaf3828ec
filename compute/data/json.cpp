#include "data/json.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

#include "io/json_text.h"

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

  std::string string() {
    std::string out;
    if (auto e = io::read_json_string(t_, i_, out); !e.empty()) error(e);
    return out;
  }

  std::string_view t_;
  size_t i_ = 0;
};

}  // namespace

Json Json::parse(std::string_view text) {
  return Parser(text).document();
}

// ---------------------------------------------------------------- writer

namespace {}  // namespace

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
      io::append_json_string(out, s_);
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
          io::append_json_string(out, items_[i].first);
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
