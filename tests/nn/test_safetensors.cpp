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

namespace laof::nn {
namespace {

namespace fs = std::filesystem;

// A fresh directory per test, removed afterwards.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() / ("laof_st_" + std::to_string(::getpid()) + "_" +
                                         info->test_suite_name() + "_" + info->name());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  std::vector<std::string> listing() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(path_)) names.push_back(e.path().filename());
    std::sort(names.begin(), names.end());
    return names;
  }

 private:
  fs::path path_;
};

template <typename T>
NamedTensor tensor(const std::string& name, std::vector<int64_t> shape, std::vector<T> values) {
  return make_tensor<T>(name, std::move(shape), values.data());
}

void write_bytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good());
}

std::vector<uint8_t> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

// A raw file: 8-byte length (header.size() unless given), the header text, then the data.
std::vector<uint8_t> raw_file(const std::string& header, const std::vector<uint8_t>& data,
                              std::optional<uint64_t> length_field = std::nullopt) {
  const uint64_t length = length_field.value_or(header.size());
  std::vector<uint8_t> out;
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<uint8_t>(length >> (8 * i)));
  out.insert(out.end(), header.begin(), header.end());
  out.insert(out.end(), data.begin(), data.end());
  return out;
}

SafetensorsFile sample_file() {
  const float nan_payload = [] {
    uint32_t bits = 0x7fc01234u;
    float f;
    std::memcpy(&f, &bits, 4);
    return f;
  }();
  SafetensorsFile f;
  f.metadata = {{"model", "mlp"},
                {"step", "12"},
                {"quotes \" and \\ and /", "line\nbreak\ttab\x01\x1f"},
                {"unicode", "\xc3\xa9t\xc3\xa9 \xf0\x9f\x98\x80"},
                {"", ""}};
  f.tensors.push_back(tensor<float>(
      "w.f32", {2, 3},
      {1.5f, -0.0f, std::numeric_limits<float>::infinity(), nan_payload,
       std::numeric_limits<float>::denorm_min(), -std::numeric_limits<float>::max()}));
  f.tensors.push_back(tensor<double>("f64", {3}, {3.141592653589793, -1e-300, 1e300}));
  f.tensors.push_back(tensor<int64_t>(
      "i64", {2}, {std::numeric_limits<int64_t>::min(), std::numeric_limits<int64_t>::max()}));
  f.tensors.push_back(tensor<uint64_t>("u64", {}, {~uint64_t{0}}));  // scalar
  f.tensors.push_back(
      tensor<int32_t>("i32", {1, 2, 2}, {-1, 0, 1, std::numeric_limits<int32_t>::min()}));
  std::vector<uint8_t> all(256);
  for (int i = 0; i < 256; ++i) all[static_cast<size_t>(i)] = static_cast<uint8_t>(i);
  f.tensors.push_back(tensor<uint8_t>("u8", {256}, all));
  f.tensors.push_back(tensor<float>("empty", {0}, {}));
  f.tensors.push_back(tensor<float>("empty2d", {4, 0}, {}));
  f.tensors.push_back(tensor<uint8_t>("odd\"name\\with \xe2\x82\xac", {3}, {7, 8, 9}));
  return f;
}

void expect_same(const SafetensorsFile& a, const SafetensorsFile& b) {
  EXPECT_EQ(a.metadata, b.metadata);
  ASSERT_EQ(a.tensors.size(), b.tensors.size());
  for (size_t i = 0; i < a.tensors.size(); ++i) {
    SCOPED_TRACE(a.tensors[i].name);
    EXPECT_EQ(a.tensors[i].name, b.tensors[i].name);
    EXPECT_EQ(a.tensors[i].dtype, b.tensors[i].dtype);
    EXPECT_EQ(a.tensors[i].shape, b.tensors[i].shape);
    EXPECT_EQ(a.tensors[i].bytes, b.tensors[i].bytes);  // bitwise
  }
}

// Expects read_safetensors(path) to throw std::runtime_error starting with "path: " and
// containing `what`.
void expect_rejected(const std::string& path, const std::string& what) {
  try {
    (void)read_safetensors(path);
    ADD_FAILURE() << path << " was accepted; expected an error containing: " << what;
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(path + ": ", 0), 0u) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << "message: " << msg << "\nexpected: " << what;
  }
}

TEST(SafetensorsRoundTrip, AllDtypesBitwiseWithMetadata) {
  TempDir dir;
  const std::string path = dir.file("all.safetensors");
  const SafetensorsFile f = sample_file();
  write_safetensors(path, f);
  const SafetensorsFile g = read_safetensors(path);
  expect_same(f, g);
  // The in-memory codec produces the same bytes as the file writer.
  EXPECT_EQ(encode_safetensors(f), read_bytes(path));
  expect_same(f, decode_safetensors(read_bytes(path)));
}

TEST(SafetensorsRoundTrip, EmptyFile) {
  TempDir dir;
  const std::string path = dir.file("empty.safetensors");
  write_safetensors(path, SafetensorsFile{});
  const std::vector<uint8_t> bytes = read_bytes(path);
  ASSERT_EQ(bytes.size(), 16u);  // length + "{}" padded to 8
  EXPECT_EQ(std::string(bytes.begin() + 8, bytes.end()), "{}      ");
  const SafetensorsFile g = read_safetensors(path);
  EXPECT_TRUE(g.metadata.empty());
  EXPECT_TRUE(g.tensors.empty());
}

TEST(SafetensorsRoundTrip, LayoutIsStandard) {
  SafetensorsFile f;
  f.metadata["k"] = "v";
  const float a[3] = {1, 2, 3};
  const float b[1] = {4};
  f.tensors.push_back(f32_tensor("a", {3}, a));
  f.tensors.push_back(f32_tensor("b", {1, 1}, b));
  const std::vector<uint8_t> bytes = encode_safetensors(f);
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | bytes[static_cast<size_t>(i)];
  EXPECT_EQ((8 + n) % 8, 0u);
  const std::string header(bytes.begin() + 8, bytes.begin() + 8 + static_cast<long>(n));
  EXPECT_EQ(header.substr(0, header.find_last_not_of(' ') + 1),
            "{\"__metadata__\":{\"k\":\"v\"},"
            "\"a\":{\"dtype\":\"F32\",\"shape\":[3],\"data_offsets\":[0,12]},"
            "\"b\":{\"dtype\":\"F32\",\"shape\":[1,1],\"data_offsets\":[12,16]}}");
  ASSERT_EQ(bytes.size(), 8 + n + 16);
  float back[4];
  std::memcpy(back, bytes.data() + 8 + n, 16);
  EXPECT_EQ(back[0], 1.f);
  EXPECT_EQ(back[3], 4.f);
}

TEST(SafetensorsRead, AcceptsOtherWritersHeaders) {
  // Unpadded, extra whitespace, fields and tensors in any order, escapes; tensors come back in
  // offset order.
  TempDir dir;
  const std::string path = dir.file("other.safetensors");
  const std::string header =
      " \n{ \"b\" : {\"data_offsets\":[4,5],\"shape\":[1],\"dtype\":\"U8\"},\t"
      "\"__metadata__\":{\"x\\/y\":\"\\u00e9\\ud83d\\ude00\\\"\"},"
      "\"a\":{\"shape\":[],\"dtype\":\"I32\",\"data_offsets\":[0,4]}}\r\n";
  write_bytes(path, raw_file(header, {1, 0, 0, 0, 200}));
  const SafetensorsFile f = read_safetensors(path);
  ASSERT_EQ(f.tensors.size(), 2u);
  EXPECT_EQ(f.tensors[0].name, "a");
  EXPECT_EQ(f.tensors[1].name, "b");
  EXPECT_EQ(to_vector<int32_t>(f.at("a")), std::vector<int32_t>{1});
  EXPECT_EQ(to_vector<uint8_t>(f.at("b")), std::vector<uint8_t>{200});
  EXPECT_EQ(f.metadata.at("x/y"), "\xc3\xa9\xf0\x9f\x98\x80\"");
}

TEST(SafetensorsRead, ZeroLengthTensorsShareOffsets) {
  TempDir dir;
  const std::string path = dir.file("zeros.safetensors");
  const std::string header =
      "{\"e1\":{\"dtype\":\"F32\",\"shape\":[0],\"data_offsets\":[4,4]},"
      "\"x\":{\"dtype\":\"F32\",\"shape\":[1],\"data_offsets\":[0,4]},"
      "\"e2\":{\"dtype\":\"F64\",\"shape\":[3,0,5],\"data_offsets\":[4,4]}}";
  write_bytes(path, raw_file(header, {0, 0, 128, 63}));
  const SafetensorsFile f = read_safetensors(path);
  ASSERT_EQ(f.tensors.size(), 3u);
  EXPECT_EQ(f.tensors[0].name, "x");
  EXPECT_EQ(to_vector<float>(f.at("x")), std::vector<float>{1.0f});
  EXPECT_TRUE(f.at("e1").bytes.empty());
  EXPECT_EQ(f.at("e2").numel(), 0);
}

TEST(SafetensorsHelpers, F32CopyOutChecksShapeAndDtype) {
  const std::vector<float> v = {1, 2, 3, 4, 5, 6};
  const NamedTensor t = f32_tensor("w", {2, 3}, v.data());
  EXPECT_EQ(t.dtype, "F32");
  EXPECT_EQ(t.numel(), 6);
  std::vector<float> out(6);
  copy_f32(t, {2, 3}, out.data());
  EXPECT_EQ(out, v);
  try {
    copy_f32(t, {3, 2}, out.data());
    ADD_FAILURE() << "shape mismatch accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "tensor 'w' has shape [2,3], expected [3,2]");
  }
  std::vector<double> d(6);
  EXPECT_THROW(copy_out<double>(t, {2, 3}, d.data()), std::runtime_error);
  NamedTensor broken = t;
  broken.bytes.pop_back();
  EXPECT_THROW(copy_f32(broken, {2, 3}, out.data()), std::runtime_error);
  EXPECT_THROW((void)f32_tensor("n", {-1}, v.data()), std::invalid_argument);

  SafetensorsFile f;
  f.tensors.push_back(t);
  EXPECT_EQ(&f.at("w"), &f.tensors[0]);
  EXPECT_EQ(f.find("nope"), nullptr);
  EXPECT_THROW((void)f.at("nope"), std::out_of_range);
  EXPECT_EQ(dtype_size("F64"), 8u);
  EXPECT_EQ(dtype_size("BF16"), 0u);
}

TEST(SafetensorsWrite, ReplacesExistingFileAndLeavesNoTemporary) {
  TempDir dir;
  const std::string path = dir.file("ckpt.safetensors");
  SafetensorsFile a;
  a.metadata["version"] = "1";
  a.tensors.push_back(tensor<int64_t>("step", {}, {1}));
  write_safetensors(path, a);
  EXPECT_EQ(dir.listing(), std::vector<std::string>{"ckpt.safetensors"});

  SafetensorsFile b = sample_file();
  b.metadata["version"] = "2";
  write_safetensors(path, b);
  EXPECT_EQ(dir.listing(), std::vector<std::string>{"ckpt.safetensors"});
  expect_same(b, read_safetensors(path));

  // A relative path (directory ".") works too.
  const fs::path old_cwd = fs::current_path();
  fs::current_path(fs::path(path).parent_path());
  write_safetensors("rel.safetensors", a);
  fs::current_path(old_cwd);
  EXPECT_EQ(dir.listing(), (std::vector<std::string>{"ckpt.safetensors", "rel.safetensors"}));
}

TEST(SafetensorsWrite, FailureKeepsOldFileAndNamesPath) {
  TempDir dir;
  const std::string path = dir.file("keep.safetensors");
  const SafetensorsFile good = sample_file();
  write_safetensors(path, good);
  const std::vector<uint8_t> before = read_bytes(path);

  auto expect_write_error = [&](const SafetensorsFile& f, const std::string& what) {
    try {
      write_safetensors(path, f);
      ADD_FAILURE() << "write accepted; expected: " << what;
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind(path + ": ", 0), 0u) << msg;
      EXPECT_NE(msg.find(what), std::string::npos) << msg;
    }
    EXPECT_EQ(read_bytes(path), before);
    EXPECT_EQ(dir.listing(), std::vector<std::string>{"keep.safetensors"});
  };

  SafetensorsFile f = good;
  f.tensors[0].bytes.pop_back();
  expect_write_error(f, "tensor 'w.f32' has 23 bytes but shape [2,3] of F32 needs 24");
  f = good;
  f.tensors.push_back(f.tensors[1]);
  expect_write_error(f, "duplicate tensor 'f64'");
  f = good;
  f.tensors[2].dtype = "BF16";
  expect_write_error(f, "unsupported dtype 'BF16'");
  f = good;
  f.tensors[2].name = "";
  expect_write_error(f, "empty name");
  f = good;
  f.tensors[2].name = "__metadata__";
  expect_write_error(f, "__metadata__");
  f = good;
  f.tensors[2].name = "bad\xff";
  expect_write_error(f, "not valid UTF-8");
  f = good;
  f.metadata["k"] = "\xc0\x80";  // overlong NUL
  expect_write_error(f, "not valid UTF-8");
  f = good;
  f.tensors[2].shape = {-2};
  expect_write_error(f, "negative dimension");

  // An unwritable destination.
  const std::string missing = dir.file("no/such/dir/x.safetensors");
  try {
    write_safetensors(missing, good);
    ADD_FAILURE() << "write into a missing directory accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(missing + ": ", 0), 0u) << e.what();
  }
}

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

TEST(SafetensorsInterop, PythonStandardLibraryCanReadIt) {
  if (std::system("command -v python3 >/dev/null 2>&1") != 0) GTEST_SKIP() << "no python3";
  TempDir dir;
  const std::string path = dir.file("py.safetensors");
  SafetensorsFile f;
  f.metadata["model"] = "mlp \xc3\xa9";
  f.tensors.push_back(tensor<float>("weight", {2, 3}, {0.f, 0.5f, 1.f, 1.5f, 2.f, -2.25f}));
  f.tensors.push_back(tensor<int64_t>("step", {}, {-42}));
  f.tensors.push_back(tensor<double>("empty", {0, 3}, {}));
  f.tensors.push_back(tensor<uint8_t>("mask", {4}, {1, 0, 1, 255}));
  write_safetensors(path, f);

  const std::string script =
      "import json, struct, sys\n"
      "b = open(sys.argv[1], \"rb\").read()\n"
      "n = struct.unpack(\"<Q\", b[:8])[0]\n"
      "assert (8 + n) % 8 == 0\n"
      "h = json.loads(b[8:8 + n].decode(\"utf-8\"))\n"
      "md = h.pop(\"__metadata__\")\n"
      "base = 8 + n\n"
      "end = 0\n"
      "for name, t in sorted(h.items(), key=lambda kv: kv[1][\"data_offsets\"]):\n"
      "    s, e = t[\"data_offsets\"]\n"
      "    assert s == end\n"
      "    end = e\n"
      "    print(name, t[\"dtype\"], t[\"shape\"])\n"
      "assert base + end == len(b)\n"
      "s, e = h[\"weight\"][\"data_offsets\"]\n"
      "w = struct.unpack(\"<6f\", b[base + s:base + e])\n"
      "print(\"weight[1][2] =\", w[5])\n"
      "s, e = h[\"step\"][\"data_offsets\"]\n"
      "print(\"step =\", struct.unpack(\"<q\", b[base + s:base + e])[0])\n"
      "print(\"model =\", md[\"model\"].encode(\"unicode_escape\").decode(\"ascii\"))\n";
  const std::string cmd = "python3 -c '" + script + "' '" + path + "' 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[256];
  while (const size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int status = ::pclose(p);
  EXPECT_EQ(status, 0) << out;
  EXPECT_EQ(out,
            "weight F32 [2, 3]\n"
            "step I64 []\n"
            "empty F64 [0, 3]\n"
            "mask U8 [4]\n"
            "weight[1][2] = -2.25\n"
            "step = -42\n"
            "model = mlp \\xe9\n");
}

}  // namespace
}  // namespace laof::nn
