// io/json.h: parse errors name the source and position, the typed getters are strict, and the
// number helpers bound digits the way printf did.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>

#include "io/json.h"

namespace laof::io {
namespace {

TEST(Json, RoundTripKeepsOrderAndExactIntegers) {
  const std::string text =
      R"({"b": 1, "a": [1, 2.5, -3e2, true, false, null], "s": "x\"y\\z\n\u00e9\ud83d\ude00", "u": 18446744073709551615, "o": {}})";
  const Json j = parse_json(text, "text");
  EXPECT_EQ(j.begin().key(), "b");
  EXPECT_EQ(get_u64(member(j, "u", "j"), "u"), 18446744073709551615ull);
  EXPECT_DOUBLE_EQ(get_double(member(j, "a", "j")[2], "a[2]"), -300);
  EXPECT_EQ(get_string(member(j, "s", "j"), "s"), "x\"y\\z\n\xc3\xa9\xf0\x9f\x98\x80");
  EXPECT_EQ(parse_json(j.dump(), "dump").dump(), j.dump());
  EXPECT_EQ(parse_json(j.dump(2), "dump(2)").dump(), j.dump());
  EXPECT_EQ((Json{{"x", 0.1}}).dump(), "{\"x\":0.1}");
  EXPECT_EQ((Json{{"n", std::nan("")}}).dump(), "{\"n\":null}");
  EXPECT_EQ(Json("a\"b\\c\n\x01").dump(), "\"a\\\"b\\\\c\\n\\u0001\"");
}

TEST(Json, ParseErrorsNameTheSourceAndPosition) {
  for (const char* bad : {"", "{", "[1,]", "{\"a\" 1}", "01", "\"abc", "[1] x", "{\"a\":tru}",
                          "\"\\ud800\"", "-", "1.", "\"\x01\""}) {
    try {
      parse_json(bad, "some.json");
      ADD_FAILURE() << "accepted: " << bad;
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("some.json: invalid JSON: ", 0), 0u) << what;
      EXPECT_NE(what.find("line 1"), std::string::npos) << what;
    }
  }
}

TEST(Json, GettersAreStrictAndNameTheMember) {
  const Json j = parse_json(R"({"n": -1, "s": "x", "f": 1.5, "big": 18446744073709551615})", "t");
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message([&] { get_u64(member(j, "n", "j"), "j.n"); }),
            "j.n is not an unsigned integer");
  EXPECT_EQ(message([&] { get_double(member(j, "s", "j"), "j.s"); }), "j.s is not a number");
  EXPECT_EQ(message([&] { get_i64(member(j, "f", "j"), "j.f"); }), "j.f is not an integer");
  EXPECT_EQ(message([&] { get_i64(member(j, "big", "j"), "j.big"); }),
            "j.big is not a 64-bit integer");
  EXPECT_EQ(message([&] { member(j, "missing", "j"); }), "j has no member 'missing'");
  EXPECT_EQ(message([&] { member(j["s"], "x", "j.s"); }), "j.s is not an object");
  EXPECT_EQ(get_i64(member(j, "n", "j"), "n"), -1);
  EXPECT_TRUE(get_bool(parse_json("true", "b"), "b"));
  EXPECT_EQ(message([&] { get_bool(member(j, "n", "j"), "j.n"); }), "j.n is not a boolean");
  EXPECT_EQ(find_member(j, "missing"), nullptr);
  EXPECT_EQ(find_member(j["s"], "x"), nullptr);
}

TEST(Json, NumberHelpersBoundTheDigits) {
  EXPECT_EQ(Json(rounded(1234.56789, 3)).dump(), "1234.568");
  EXPECT_EQ(Json(rounded(2.0, 1)).dump(), "2.0");
  EXPECT_EQ(Json(significant(0.123456789012, 9)).dump(), "0.123456789");
  EXPECT_EQ(Json(significant(static_cast<double>(0.1f), 9)).dump(), "0.100000001");
  EXPECT_EQ(Json(whole_number(1234.5)).dump(), "1235");
  EXPECT_TRUE(whole_number(std::numeric_limits<double>::infinity()).is_null());
  EXPECT_EQ(Json(rounded(std::nan(""), 3)).dump(), "null");
  EXPECT_EQ(number(7.0).dump(), "7");
  EXPECT_EQ(number(-0.0).dump(), "0");
  EXPECT_EQ(number(2.5).dump(), "2.5");
  EXPECT_EQ(number(1e300).dump(), "1e+300");
  EXPECT_TRUE(number(std::nan("")).is_null());
}

TEST(Json, ReadJsonFileNamesTheFile) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("laof_json_" + std::to_string(::getpid()) + ".json");
  std::ofstream(path) << "{\"a\": [1, 2]}";
  EXPECT_EQ(read_json_file(path.string()).dump(), "{\"a\":[1,2]}");
  std::ofstream(path) << "{\"a\": [1, 2}";
  try {
    read_json_file(path.string());
    ADD_FAILURE() << "read a corrupt file";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(path.string() + ": invalid JSON", 0), 0u) << e.what();
  }
  std::filesystem::remove(path);
  try {
    read_json_file(path.string());
    ADD_FAILURE() << "read a missing file";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), path.string() + ": cannot open");
  }
}

}  // namespace
}  // namespace laof::io
