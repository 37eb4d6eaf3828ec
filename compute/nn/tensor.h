#pragma once
// Tensor: a float32 array with a shape (row-major; images are NCHW, batches of vectors [N, D]).
// A tensor either owns 64-byte aligned storage (shared between copies and reshapes) or is a
// non-owning view into someone else's buffer (e.g. a slot of a model's flat parameter buffer).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace laof::nn {

using Shape = std::vector<int>;

int64_t numel(const Shape& s);
std::string to_string(const Shape& s);

class Tensor {
 public:
  Tensor() = default;
  static Tensor zeros(Shape s);
  static Tensor empty(Shape s);  // uninitialised contents
  static Tensor full(Shape s, float value);
  static Tensor from(Shape s, const std::vector<float>& values);  // copies; sizes must match
  static Tensor view(float* data, Shape s);                       // non-owning

  bool defined() const { return data_ != nullptr || shape_.size() > 0; }
  float* data() { return data_; }
  const float* data() const { return data_; }
  const Shape& shape() const { return shape_; }
  int rank() const { return static_cast<int>(shape_.size()); }
  int dim(int i) const;  // negative i counts from the end
  int64_t size() const { return numel(shape_); }
  float& operator[](int64_t i) { return data_[i]; }
  float operator[](int64_t i) const { return data_[i]; }

  Tensor reshaped(Shape s) const;  // same storage; sizes must match
  Tensor clone() const;            // owning deep copy
  void fill(float value);

 private:
  Shape shape_;
  float* data_ = nullptr;
  std::shared_ptr<float> storage_;
};

// Owned tensor storage in bytes (all threads together; each block rounded up to 64 bytes,
// views not counted): `live` is what Tensor::empty has handed out and not yet been released,
// `peak` the most `live` has been since the last reset_storage_peak() (which sets it to
// `live`). What the benchmark reports as a step's activation and workspace peak
// (compute/bench/train_bench.h); blocks kept in the storage cache for reuse are not live.
struct StorageBytes {
  int64_t live = 0;
  int64_t peak = 0;
};
StorageBytes storage_bytes();
void reset_storage_peak();

// Throws std::invalid_argument("<what>: expected shape [..], got [..]") unless t has shape s.
void check_shape(const Tensor& t, const Shape& s, const char* what);

}  // namespace laof::nn
