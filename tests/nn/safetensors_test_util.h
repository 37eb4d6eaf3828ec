#pragma once
// Helpers shared by the safetensors tests (test_safetensors.cpp: round trips, writes and
// interop; test_safetensors_corrupt.cpp: rejected files): a per-test temporary directory, raw
// file bytes, a sample file with every dtype, and the "names the file" error check.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/temp_dir.h"
#include "nn/safetensors.h"

namespace laof::nn::safetensors_test {

namespace fs = std::filesystem;

using laof::test::TempDir;  // tests/common/temp_dir.h

template <typename T>
NamedTensor tensor(const std::string& name, std::vector<int64_t> shape, std::vector<T> values) {
  return make_tensor<T>(name, std::move(shape), values.data());
}

inline void write_bytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good());
}

inline std::vector<uint8_t> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

// A raw file: 8-byte length (header.size() unless given), the header text, then the data.
inline std::vector<uint8_t> raw_file(const std::string& header, const std::vector<uint8_t>& data,
                                     std::optional<uint64_t> length_field = std::nullopt) {
  const uint64_t length = length_field.value_or(header.size());
  std::vector<uint8_t> out;
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<uint8_t>(length >> (8 * i)));
  out.insert(out.end(), header.begin(), header.end());
  out.insert(out.end(), data.begin(), data.end());
  return out;
}

inline SafetensorsFile sample_file() {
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

inline void expect_same(const SafetensorsFile& a, const SafetensorsFile& b) {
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
inline void expect_rejected(const std::string& path, const std::string& what) {
  try {
    (void)read_safetensors(path);
    ADD_FAILURE() << path << " was accepted; expected an error containing: " << what;
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(path + ": ", 0), 0u) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << "message: " << msg << "\nexpected: " << what;
  }
}

}  // namespace laof::nn::safetensors_test
