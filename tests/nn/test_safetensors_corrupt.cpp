// Corrupt safetensors files: every malformed header, offset and size is rejected with an error
// that names the file, and random mutations of a valid file never crash the reader.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "nn/rng.h"
#include "nn/safetensors.h"
#include "safetensors_test_util.h"

namespace laof::nn {
namespace {

using namespace safetensors_test;

struct Corrupt {
  std::string label;
  std::vector<uint8_t> bytes;
  std::string what;  // substring expected in the message (after "<path>: ")
};

std::string t1(const std::string& body) {
  return "{\"w\":{" + body + "}}";
}

std::vector<Corrupt> corrupt_cases() {
  const std::vector<uint8_t> sixteen(16, 0);
  const std::string ok_w = "\"dtype\":\"F32\",\"shape\":[2,2],\"data_offsets\":[0,16]";
  std::vector<Corrupt> c;
  const std::vector<uint8_t> valid = encode_safetensors(sample_file());
  c.push_back({"empty file", {}, "too short"});
  c.push_back({"truncated length", {1, 2, 3}, "too short"});
  c.push_back({"truncated in header", std::vector<uint8_t>(valid.begin(), valid.begin() + 40),
               "exceeds the file size"});
  c.push_back({"truncated in data", std::vector<uint8_t>(valid.begin(), valid.end() - 5),
               "extend past the data buffer"});
  c.push_back({"header length too big", raw_file(t1(ok_w), sixteen, uint64_t{1} << 62),
               "exceeds the limit"});
  c.push_back(
      {"header length max", raw_file(t1(ok_w), sixteen, ~uint64_t{0}), "exceeds the limit"});
  c.push_back(
      {"header length past end", raw_file(t1(ok_w), sixteen, 1000), "exceeds the file size"});
  c.push_back({"header length zero", raw_file("", sixteen, 0), "header length is 0"});
  c.push_back({"header length short", raw_file(t1(ok_w), sixteen, 10), "invalid JSON header"});
  c.push_back({"not an object", raw_file("[1,2]", {}), "must be a JSON object"});
  c.push_back({"missing colon", raw_file("{\"w\" {}}", {}), "expected ':'"});
  c.push_back(
      {"trailing comma", raw_file("{\"w\":{" + ok_w + "},}", sixteen), "expected a string"});
  c.push_back({"unterminated string", raw_file("{\"w", {}), "unterminated string"});
  c.push_back({"unclosed object", raw_file("{\"w\":{" + ok_w + "}", sixteen), "header ends"});
  c.push_back({"garbage after", raw_file("{} x", {}), "unexpected data after"});
  c.push_back({"two objects", raw_file("{}{}", {}), "unexpected data after"});
  c.push_back({"nul padding", raw_file(std::string("{}\0\0", 4), {}), "unexpected data after"});
  c.push_back({"deep nesting", raw_file("{\"__metadata__\":" + std::string(100000, '['), {}),
               "__metadata__ must be an object"});
  c.push_back({"literal", raw_file("{\"w\":true}", {}), "must be an object"});
  c.push_back({"control char", raw_file("{\"a\nb\":{}}", {}), "control character"});
  c.push_back({"bad escape", raw_file("{\"a\\qb\":{}}", {}), "bad escape"});
  c.push_back({"bad hex", raw_file("{\"a\\u12g4\":{}}", {}), "bad hex digit"});
  c.push_back({"lone surrogate", raw_file("{\"a\\ud800\":{}}", {}), "unpaired high surrogate"});
  c.push_back({"lone low surrogate", raw_file("{\"a\\udc00\":{}}", {}), "unpaired low surrogate"});
  c.push_back({"invalid utf8", raw_file("{\"a\xff\":{}}", {}), "not valid UTF-8"});
  c.push_back(
      {"float offset",
       raw_file(t1("\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[0,4.0]"), {0, 0, 0, 0}),
       "must be an integer"});
  c.push_back(
      {"exponent",
       raw_file(t1("\"dtype\":\"F32\",\"shape\":[1e0],\"data_offsets\":[0,4]"), {0, 0, 0, 0}),
       "must be an integer"});
  c.push_back(
      {"negative dim",
       raw_file(t1("\"dtype\":\"F32\",\"shape\":[-1],\"data_offsets\":[0,4]"), {0, 0, 0, 0}),
       "must not be negative"});
  c.push_back(
      {"leading zero",
       raw_file(t1("\"dtype\":\"F32\",\"shape\":[01],\"data_offsets\":[0,4]"), {0, 0, 0, 0}),
       "leading zero"});
  c.push_back(
      {"huge integer",
       raw_file(t1("\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[0,99999999999999999999]"),
                {0, 0, 0, 0}),
       "too large"});
  c.push_back(
      {"dim too large",
       raw_file(t1("\"dtype\":\"F32\",\"shape\":[9223372036854775808],\"data_offsets\":[0,4]"),
                {0, 0, 0, 0}),
       "too large"});
  c.push_back(
      {"shape overflow",
       raw_file(t1("\"dtype\":\"F64\",\"shape\":[4294967296,4294967296],\"data_offsets\":[0,0]"),
                {}),
       "more than 2^64 bytes"});
  c.push_back({"offsets one int",
               raw_file(t1("\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[4]"), {0, 0, 0, 0}),
               "data_offsets must be an array of two integers"});
  c.push_back(
      {"offsets three ints",
       raw_file(t1("\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[0,4,8]"), {0, 0, 0, 0}),
       "data_offsets must be an array of two integers"});
  c.push_back({"wrong offsets",
               raw_file(t1("\"dtype\":\"F32\",\"shape\":[2,2],\"data_offsets\":[0,12]"),
                        std::vector<uint8_t>(12)),
               "tensor 'w' data_offsets [0,12) do not match shape [2,2] of F32 (16 bytes)"});
  c.push_back({"reversed offsets",
               raw_file(t1("\"dtype\":\"U8\",\"shape\":[0],\"data_offsets\":[4,0]"), {0, 0, 0, 0}),
               "end before they begin"});
  c.push_back({"offsets past buffer",
               raw_file(t1("\"dtype\":\"U8\",\"shape\":[8],\"data_offsets\":[0,8]"), {0, 0, 0, 0}),
               "extend past the data buffer (4 bytes)"});
  c.push_back({"overlapping",
               raw_file("{\"a\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":[0,8]},"
                        "\"b\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":[4,12]}}",
                        std::vector<uint8_t>(12)),
               "tensor 'b' data_offsets [4,12) overlap tensor 'a' data_offsets [0,8)"});
  c.push_back({"same range twice",
               raw_file("{\"a\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":[0,8]},"
                        "\"b\":{\"dtype\":\"I32\",\"shape\":[2],\"data_offsets\":[0,8]}}",
                        std::vector<uint8_t>(8)),
               "overlap"});
  c.push_back({"gap",
               raw_file("{\"a\":{\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[0,4]},"
                        "\"b\":{\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[8,12]}}",
                        std::vector<uint8_t>(12)),
               "gap in the data buffer: bytes [4,8)"});
  c.push_back({"not starting at 0",
               raw_file(t1("\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[4,8]"),
                        std::vector<uint8_t>(8)),
               "gap in the data buffer: bytes [0,4)"});
  c.push_back({"trailing bytes", raw_file(t1(ok_w), std::vector<uint8_t>(20)),
               "the data buffer has 20 bytes but the tensors end at 16"});
  c.push_back({"no tensors but data", raw_file("{}", {1}), "the data buffer has 1 bytes"});
  c.push_back({"bad dtype",
               raw_file(t1("\"dtype\":\"F16\",\"shape\":[1],\"data_offsets\":[0,2]"), {0, 0}),
               "tensor 'w': unsupported dtype 'F16'"});
  c.push_back({"dtype not string",
               raw_file(t1("\"dtype\":4,\"shape\":[1],\"data_offsets\":[0,4]"), {0, 0, 0, 0}),
               "dtype must be a string"});
  c.push_back({"duplicate name",
               raw_file("{\"a\":{\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[0,4]},"
                        "\"a\":{\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[4,8]}}",
                        std::vector<uint8_t>(8)),
               "duplicate tensor 'a'"});
  c.push_back({"duplicate name via escape",
               raw_file("{\"a\":{\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[0,4]},"
                        "\"\\u0061\":{\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[4,8]}}",
                        std::vector<uint8_t>(8)),
               "duplicate tensor 'a'"});
  c.push_back({"duplicate field", raw_file(t1(ok_w + ",\"dtype\":\"F32\""), sixteen),
               "duplicate field dtype"});
  c.push_back(
      {"unknown field", raw_file(t1(ok_w + ",\"stride\":[1]"), sixteen), "unknown field 'stride'"});
  c.push_back({"missing shape",
               raw_file(t1("\"dtype\":\"F32\",\"data_offsets\":[0,4]"), {0, 0, 0, 0}),
               "tensor 'w' has no shape"});
  c.push_back({"missing offsets", raw_file(t1("\"dtype\":\"F32\",\"shape\":[1]"), {0, 0, 0, 0}),
               "tensor 'w' has no data_offsets"});
  c.push_back({"empty tensor object", raw_file("{\"w\":{}}", {}), "has no dtype"});
  c.push_back({"empty name", raw_file("{\"\":{" + ok_w + "}}", sixteen), "empty name"});
  c.push_back({"metadata not strings", raw_file("{\"__metadata__\":{\"a\":1}}", {}),
               "__metadata__ value of 'a' must be a string"});
  c.push_back(
      {"metadata nested", raw_file("{\"__metadata__\":{\"a\":{}}}", {}), "must be a string"});
  c.push_back({"duplicate metadata", raw_file("{\"__metadata__\":{},\"__metadata__\":{}}", {}),
               "duplicate __metadata__"});
  c.push_back({"duplicate metadata key",
               raw_file("{\"__metadata__\":{\"k\":\"1\",\"k\":\"2\"}}", {}),
               "duplicate __metadata__ key 'k'"});
  c.push_back({"hostile name is escaped", raw_file("{\"a\\u001b[31m\":{\"dtype\":\"X\"}}", {}),
               "tensor 'a\\x1b[31m': unsupported dtype 'X'"});
  return c;
}

TEST(SafetensorsCorrupt, EachIsRejectedWithAMessageNamingTheFile) {
  TempDir dir;
  int i = 0;
  for (const Corrupt& c : corrupt_cases()) {
    SCOPED_TRACE(c.label);
    const std::string path = dir.file("bad" + std::to_string(i++) + ".safetensors");
    write_bytes(path, c.bytes);
    expect_rejected(path, c.what);
    // The in-memory decoder rejects the same bytes the same way.
    try {
      (void)decode_safetensors(c.bytes, "mem.bin");
      ADD_FAILURE() << "decode accepted";
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()).rfind("mem.bin: ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find(c.what), std::string::npos) << e.what();
    }
  }
}

TEST(SafetensorsCorrupt, ExactMessageForMismatchedOffsets) {
  TempDir dir;
  const std::string path = dir.file("ckpt.safetensors");
  write_bytes(path, raw_file(t1("\"dtype\":\"F32\",\"shape\":[2,2],\"data_offsets\":[0,12]"),
                             std::vector<uint8_t>(12)));
  try {
    (void)read_safetensors(path);
    FAIL() << "accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()),
              path + ": tensor 'w' data_offsets [0,12) do not match shape [2,2] of F32 (16 bytes)");
  }
}

TEST(SafetensorsCorrupt, MissingFileFifoAndDirectory) {
  TempDir dir;
  expect_rejected(dir.file("absent.safetensors"), "cannot open");
  const std::string fifo = dir.file("fifo.safetensors");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  expect_rejected(fifo, "not a regular file");  // must not block waiting for a writer
  const std::string sub = dir.file("subdir");
  fs::create_directory(sub);
  expect_rejected(sub, "not a regular file");
}

TEST(SafetensorsCorrupt, RandomMutationsNeverCrash) {
  // Flip, overwrite and truncate bytes of a valid file; every result either decodes or throws
  // std::runtime_error (run under ASan/UBSan to check for memory errors too).
  const std::vector<uint8_t> valid = encode_safetensors(sample_file());
  CounterRng rng(2024, {1});
  int accepted = 0;
  for (int iter = 0; iter < 3000; ++iter) {
    std::vector<uint8_t> b = valid;
    const int edits = 1 + static_cast<int>(rng.uniform_index(4));
    for (int e = 0; e < edits; ++e) {
      const size_t pos = static_cast<size_t>(rng.uniform_index(b.size()));
      switch (rng.uniform_index(4)) {
        case 0:
          b[pos] ^= static_cast<uint8_t>(1u << rng.uniform_index(8));
          break;
        case 1:
          b[pos] = static_cast<uint8_t>(rng.next_u32());
          break;
        case 2:
          b[pos] = static_cast<uint8_t>("{}[],:\"\\0123456789 -"[rng.uniform_index(20)]);
          break;
        default:
          b.resize(pos);
          break;
      }
      if (b.empty()) break;
    }
    try {
      const SafetensorsFile f = decode_safetensors(b, "mutant");
      ++accepted;
      // Whatever is accepted is self-consistent and re-encodes.
      for (const NamedTensor& t : f.tensors) {
        ASSERT_EQ(t.bytes.size(), static_cast<size_t>(t.numel()) * dtype_size(t.dtype));
      }
      (void)encode_safetensors(f);
    } catch (const std::runtime_error& e) {
      ASSERT_EQ(std::string(e.what()).rfind("mutant: ", 0), 0u) << e.what();
    }
  }
  EXPECT_LT(accepted, 3000);
}

}  // namespace
}  // namespace laof::nn
