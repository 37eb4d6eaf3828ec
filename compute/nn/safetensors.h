#pragma once
// Reader and writer for the safetensors format (https://github.com/huggingface/safetensors):
//
//   [8 bytes]  N, little-endian uint64: the header length
//   [N bytes]  UTF-8 JSON object, padded with trailing spaces (the writer pads so 8 + N is a
//              multiple of 8):
//              {"__metadata__":{"key":"value",...},
//               "name":{"dtype":"F32","shape":[2,3],"data_offsets":[begin,end]},...}
//   [rest]     the data buffer: each tensor's elements, row-major, little-endian, at bytes
//              [begin, end) of the buffer
//
// Supported dtypes: F32, F64, I64, U64, I32, U8. The writer lays tensors out contiguously in
// vector order and writes "__metadata__" only when the metadata is not empty.
//
// The reader is strict, for files that may be truncated, corrupted or hostile: header length
// <= 100 MiB and within the file; the header must be exactly the grammar above (strings with
// JSON escapes and valid UTF-8, non-negative integers, no unknown or repeated fields, no duplicate
// tensor names, metadata values must be strings); every tensor's end - begin must equal
// dtype size * prod(shape); sorted by offset, the tensors must tile the data buffer exactly
// (start at 0, no gaps, no overlaps, end at the end of the file). Everything is checked before
// any tensor memory is allocated, and all arithmetic is overflow checked. Every problem throws
// std::runtime_error whose message starts with the file name, e.g.
//   "ckpt.safetensors: tensor 'w' data_offsets [0,12) do not match shape [2,2] of F32 (16 bytes)"
// Tensors are returned in data-offset order (which is the writer's order).
#include <cstdint>
#include <cstring>
#include <map>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace laof::nn {

struct NamedTensor {
  std::string name;
  std::string dtype;           // "F32", "F64", "I64", "U64", "I32" or "U8"
  std::vector<int64_t> shape;  // [] is a scalar (one element); a 0 anywhere means empty
  std::vector<uint8_t> bytes;  // row-major, little-endian; size = dtype_size * numel

  int64_t numel() const;  // product of shape (1 for a scalar)
};

struct SafetensorsFile {
  std::map<std::string, std::string> metadata;
  std::vector<NamedTensor> tensors;

  // Throws std::out_of_range naming the tensor when absent.
  const NamedTensor& at(const std::string& name) const;
  const NamedTensor* find(const std::string& name) const;  // nullptr when absent
};

// Bytes per element of a supported dtype; 0 for anything else.
size_t dtype_size(std::string_view dtype);
std::string shape_to_string(std::span<const int64_t> shape);  // "[2,3]"

// Writes atomically (io/atomic_file.h: a hidden temporary file in the same directory, fsynced and
// renamed over path, then the directory fsynced). On failure the temporary file is removed and
// std::runtime_error naming path is thrown (the old file at path, if any, is untouched).
// Invalid contents (unknown dtype, byte count not matching the shape, duplicate or empty names,
// a tensor named "__metadata__", strings that are not UTF-8) throw before anything is written.
// Two writers of the same path at the same time: the last rename wins, each file whole.
void write_safetensors(const std::string& path, const SafetensorsFile& f);
SafetensorsFile read_safetensors(const std::string& path);
// The metadata alone, with the header checked as read_safetensors checks it; no tensor is read.
std::map<std::string, std::string> read_safetensors_metadata(const std::string& path);

// The same format in memory. `name` is used in error messages in place of a file name.
std::vector<uint8_t> encode_safetensors(const SafetensorsFile& f,
                                        const std::string& name = "<memory>");
SafetensorsFile decode_safetensors(std::span<const uint8_t> data,
                                   const std::string& name = "<memory>");

// Typed helpers. dtype_of<T>() is the dtype string for float, double, int64_t, uint64_t, int32_t
// and uint8_t.
template <typename T>
constexpr const char* dtype_of() {
  if constexpr (std::is_same_v<T, float>)
    return "F32";
  else if constexpr (std::is_same_v<T, double>)
    return "F64";
  else if constexpr (std::is_same_v<T, int64_t>)
    return "I64";
  else if constexpr (std::is_same_v<T, uint64_t>)
    return "U64";
  else if constexpr (std::is_same_v<T, int32_t>)
    return "I32";
  else if constexpr (std::is_same_v<T, uint8_t>)
    return "U8";
  else
    static_assert(sizeof(T) == 0, "unsupported safetensors element type");
}

namespace safetensors_detail {
// numel of shape; throws std::invalid_argument for negative dims or overflow.
int64_t checked_numel(std::span<const int64_t> shape);
// Throws std::runtime_error "<tensor name>: ..." unless t has dtype `dtype` and shape `shape`.
void check_tensor(const NamedTensor& t, const char* dtype, const std::vector<int64_t>& shape);
}  // namespace safetensors_detail

// A tensor holding a copy of numel(shape) elements from data (host order is little-endian).
template <typename T>
NamedTensor make_tensor(std::string name, std::vector<int64_t> shape, const T* data) {
  NamedTensor t;
  t.name = std::move(name);
  t.dtype = dtype_of<T>();
  const auto n = static_cast<size_t>(safetensors_detail::checked_numel(shape));
  t.shape = std::move(shape);
  t.bytes.resize(n * sizeof(T));
  if (n > 0) std::memcpy(t.bytes.data(), data, n * sizeof(T));
  return t;
}

// Copies t's elements into out[0..numel). Throws std::runtime_error naming the tensor unless its
// dtype is dtype_of<T>() and its shape is exactly `shape`.
template <typename T>
void copy_out(const NamedTensor& t, const std::vector<int64_t>& shape, T* out) {
  safetensors_detail::check_tensor(t, dtype_of<T>(), shape);
  if (!t.bytes.empty()) std::memcpy(out, t.bytes.data(), t.bytes.size());
}

template <typename T>
std::vector<T> to_vector(const NamedTensor& t) {
  std::vector<T> v(static_cast<size_t>(safetensors_detail::checked_numel(t.shape)));
  copy_out(t, t.shape, v.data());
  return v;
}

// float32 conveniences.
inline NamedTensor f32_tensor(std::string name, std::vector<int64_t> shape, const float* data) {
  return make_tensor<float>(std::move(name), std::move(shape), data);
}
inline void copy_f32(const NamedTensor& t, const std::vector<int64_t>& shape, float* out) {
  copy_out<float>(t, shape, out);
}

}  // namespace laof::nn
