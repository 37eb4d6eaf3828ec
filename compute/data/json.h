#pragma once
// A small JSON value with a parser and a writer, for dataset manifests (no external library).
//
// Objects keep their members in insertion order. Numbers keep their text, so 64-bit integers
// (seeds) survive exactly: as_u64() / as_i64() parse the text, as_double() converts.
// parse() accepts RFC 8259 JSON (UTF-8, \u escapes including surrogate pairs) and throws
// std::runtime_error "JSON: <what> at line L, column C" on anything else.
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace laof::data {

class Json {
 public:
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject };

  Json() = default;
  static Json null() { return Json(); }
  static Json boolean(bool b);
  static Json number(double v);
  static Json number(int64_t v);
  static Json number(uint64_t v);
  static Json number(int v) { return number(static_cast<int64_t>(v)); }
  // A number from its JSON text (used by the parser, which has checked the syntax).
  static Json number_text(std::string text);
  static Json string(std::string s);
  static Json array();
  static Json object();

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::kNull; }
  bool is_object() const { return type_ == Type::kObject; }
  bool is_array() const { return type_ == Type::kArray; }
  bool is_string() const { return type_ == Type::kString; }
  bool is_number() const { return type_ == Type::kNumber; }

  // Typed access; throw std::runtime_error naming `what` (e.g. "files[2].path") on mismatch.
  bool as_bool(const std::string& what = "value") const;
  double as_double(const std::string& what = "value") const;
  int64_t as_i64(const std::string& what = "value") const;
  uint64_t as_u64(const std::string& what = "value") const;
  const std::string& as_string(const std::string& what = "value") const;

  // Arrays.
  void push(Json v);
  size_t size() const { return items_.size(); }
  const Json& operator[](size_t i) const { return items_[i].second; }
  // Objects.
  void set(const std::string& key, Json v);  // replaces an existing member
  const Json* find(const std::string& key) const;
  const Json& at(const std::string& key, const std::string& what = "object") const;  // throws
  const std::vector<std::pair<std::string, Json>>& members() const { return items_; }

  static Json parse(std::string_view text);
  // indent < 0: one line; otherwise pretty-printed with `indent` spaces.
  std::string dump(int indent = -1) const;

 private:
  void dump_to(std::string& out, int indent, int depth) const;
  Type type_ = Type::kNull;
  bool b_ = false;
  std::string s_;                                    // string value, or a number's text
  std::vector<std::pair<std::string, Json>> items_;  // array items (empty keys) or members
};

}  // namespace laof::data
