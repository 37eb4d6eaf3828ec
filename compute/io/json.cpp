#include "io/json.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace laof::io {
namespace {
[[noreturn]] void not_a(const std::string& what, const char* type) {
  throw std::runtime_error(what + " is not " + type);
}
}  // namespace

Json parse_json(std::string_view text, const std::string& where) {
  try {
    return Json::parse(text.begin(), text.end());
  } catch (const Json::parse_error& e) {
    throw std::runtime_error(where + ": invalid JSON: " + e.what());
  }
}

Json read_json_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw std::runtime_error(path + ": read failed");
  return parse_json(ss.str(), path);
}

const Json* find_member(const Json& o, const std::string& key) {
  if (!o.is_object()) return nullptr;
  const auto it = o.find(key);
  return it == o.end() ? nullptr : &*it;
}

const Json& member(const Json& o, const std::string& key, const std::string& what) {
  if (!o.is_object()) not_a(what, "an object");
  const Json* v = find_member(o, key);
  if (v == nullptr) throw std::runtime_error(what + " has no member '" + key + "'");
  return *v;
}

bool get_bool(const Json& v, const std::string& what) {
  if (!v.is_boolean()) not_a(what, "a boolean");
  return v.get<bool>();
}

double get_double(const Json& v, const std::string& what) {
  if (!v.is_number()) not_a(what, "a number");
  return v.get<double>();
}

int64_t get_i64(const Json& v, const std::string& what) {
  if (v.is_number_unsigned()) {
    const auto u = v.get<uint64_t>();
    if (u > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()))
      not_a(what, "a 64-bit integer");
    return static_cast<int64_t>(u);
  }
  if (!v.is_number_integer()) not_a(what, "an integer");
  return v.get<int64_t>();
}

uint64_t get_u64(const Json& v, const std::string& what) {
  if (!v.is_number_unsigned()) not_a(what, "an unsigned integer");
  return v.get<uint64_t>();
}

const std::string& get_string(const Json& v, const std::string& what) {
  if (!v.is_string()) not_a(what, "a string");
  return v.get_ref<const std::string&>();
}

Json number(double v) {
  if (!std::isfinite(v)) return nullptr;
  if (std::fabs(v) < 9007199254740992.0 && v == std::trunc(v)) return static_cast<int64_t>(v);
  return v;
}

void print_line(const Json& j) {
  // Bytes that are not UTF-8 (a host or job name) print as U+FFFD rather than failing.
  const std::string text = j.dump(-1, ' ', false, Json::error_handler_t::replace) + "\n";
  std::fwrite(text.data(), 1, text.size(), stdout);
  std::fflush(stdout);
}

double rounded(double v, int decimals) {
  if (!std::isfinite(v)) return v;
  char buf[400];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return std::strtod(buf, nullptr);
}

double significant(double v, int digits) {
  if (!std::isfinite(v)) return v;
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return std::strtod(buf, nullptr);
}

Json whole_number(double v) {
  if (!std::isfinite(v) || std::fabs(v) >= 9.2e18) return nullptr;
  return static_cast<int64_t>(std::llround(v));
}

}  // namespace laof::io
