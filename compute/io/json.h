#pragma once
// JSON for every file and line laof reads or writes outside the safetensors header (which has
// its own validating parser, nn/safetensors_header.h): dataset manifests, run logs, benchmark
// lines, the client's --json output. On nlohmann::json; `Json` keeps object members in
// insertion order, so what users see keeps its key order.
//
// Reading: parse_json / read_json_file throw std::runtime_error "<where>: invalid JSON: ..."
// (nlohmann's message, with line and column). The typed getters below check the type
// strictly (no silent float-to-integer conversion) and throw std::runtime_error
// "<what> is not <type>" / "<what> has no member '<key>'", `what` naming the member, e.g.
// "files[2].trajectories[0].T"; callers prefix the file name.
//
// Writing: Json::dump() (compact: {"a":1,"b":"x"}) or dump(indent). Doubles print as the
// shortest text that reads back the same value, non-finite ones as null; rounded(),
// significant() and whole_number() bound the digits of measured values the way printf's
// %.Nf / %.Ng / %.0f did.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace laof::io {

using Json = nlohmann::ordered_json;

Json parse_json(std::string_view text, const std::string& where);
// The whole file parsed; throws naming `path` when it cannot be read or is not JSON.
Json read_json_file(const std::string& path);

// The member `key` of object o, or nullptr when o is not an object or has no such member.
const Json* find_member(const Json& o, const std::string& key);
// The member `key` of object o; throws when o (named `what`) is not an object or lacks it.
const Json& member(const Json& o, const std::string& key, const std::string& what);

bool get_bool(const Json& v, const std::string& what);
double get_double(const Json& v, const std::string& what);  // any number
int64_t get_i64(const Json& v, const std::string& what);    // an integer that fits
uint64_t get_u64(const Json& v, const std::string& what);   // a non-negative integer
const std::string& get_string(const Json& v, const std::string& what);

// A double as JSON with integral values as integers (1, not 1.0; |v| < 2^53), the others as
// the shortest text that reads back the same value; null when not finite.
Json number(double v);

// Prints j compact on one line of stdout and flushes it (the client's --json and bench lines).
void print_line(const Json& j);

// v rounded to `decimals` places after the point (as printf "%.<decimals>f" would print it).
double rounded(double v, int decimals);
// v rounded to `digits` significant digits (as printf "%.<digits>g" would print it).
double significant(double v, int digits);
// v rounded to an integer (printf "%.0f"), as a JSON integer; null when v is not finite.
Json whole_number(double v);

}  // namespace laof::io
