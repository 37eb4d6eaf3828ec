// Safetensors round trips (every dtype, metadata, layout), other writers' headers, atomic
// writes, and interop with a Python reader; corrupt files are in test_safetensors_corrupt.cpp.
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
