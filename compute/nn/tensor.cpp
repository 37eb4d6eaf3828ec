#include "nn/tensor.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <mutex>
#include <new>
#include <stdexcept>
#include <unordered_map>
#include <vector>

namespace laof::nn {

int64_t numel(const Shape& s) {
  int64_t n = 1;
  for (int d : s) {
    if (d < 0) throw std::invalid_argument("negative dimension in shape " + to_string(s));
    n *= d;
  }
  return n;
}

std::string to_string(const Shape& s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) {
    if (i) out += ",";
    out += std::to_string(s[i]);
  }
  return out + "]";
}

namespace {
// Storage cache. Activations are large (up to tens of MiB), short-lived, and the same sizes
// recur every training step. glibc serves such blocks with mmap and unmaps them on free, so
// every step page-faulted its whole working set again (perf stat on `laof bench nn --only
// train --quick`: 2.4 M page faults, 40 % of the time in the kernel). Freed blocks are kept
// here by exact size and handed out again; the cache holds at most kMaxCachedBytes.
constexpr size_t kMaxCachedBytes = size_t{6} << 30;

class BlockCache {
 public:
  void* take(size_t bytes) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      live_ += bytes;
      peak_ = std::max(peak_, live_);
      auto it = free_.find(bytes);
      if (it != free_.end() && !it->second.empty()) {
        void* p = it->second.back();
        it->second.pop_back();
        cached_ -= bytes;
        return p;
      }
    }
    void* p = std::aligned_alloc(64, bytes);
    if (p == nullptr) throw std::bad_alloc();
    return p;
  }
  void give(void* p, size_t bytes) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      live_ -= bytes;
      if (cached_ + bytes <= kMaxCachedBytes) {
        free_[bytes].push_back(p);
        cached_ += bytes;
        return;
      }
    }
    std::free(p);
  }
  StorageBytes bytes() {
    std::lock_guard<std::mutex> lock(mu_);
    return {static_cast<int64_t>(live_), static_cast<int64_t>(peak_)};
  }
  void reset_peak() {
    std::lock_guard<std::mutex> lock(mu_);
    peak_ = live_;
  }

 private:
  std::mutex mu_;
  std::unordered_map<size_t, std::vector<void*>> free_;
  size_t cached_ = 0;
  size_t live_ = 0;  // bytes handed out by take() and not yet given back
  size_t peak_ = 0;  // the most live_ has been since the last reset_peak()
};

BlockCache& cache() {
  static BlockCache* c = new BlockCache;  // never destroyed: tensors may outlive statics
  return *c;
}
}  // namespace

StorageBytes storage_bytes() {
  return cache().bytes();
}

void reset_storage_peak() {
  cache().reset_peak();
}

Tensor Tensor::empty(Shape s) {
  Tensor t;
  const int64_t n = numel(s);
  t.shape_ = std::move(s);
  size_t bytes = ((static_cast<size_t>(n) * sizeof(float) + 63) / 64) * 64;
  if (bytes == 0) bytes = 64;
  void* p = cache().take(bytes);
  t.storage_ =
      std::shared_ptr<float>(static_cast<float*>(p), [bytes](float* q) { cache().give(q, bytes); });
  t.data_ = t.storage_.get();
  // LAOF_POISON_EMPTY=1: uninitialised storage is NaN, so an op that reads what it did not
  // write shows up as NaN (a debugging aid; off by default).
  static const bool poison = [] {
    const char* e = std::getenv("LAOF_POISON_EMPTY");
    return e != nullptr && e[0] == '1';
  }();
  if (poison)
    std::fill(t.data_, t.data_ + bytes / sizeof(float), std::numeric_limits<float>::quiet_NaN());
  return t;
}

Tensor Tensor::zeros(Shape s) {
  Tensor t = empty(std::move(s));
  std::memset(t.data_, 0, static_cast<size_t>(t.size()) * sizeof(float));
  return t;
}

Tensor Tensor::full(Shape s, float value) {
  Tensor t = empty(std::move(s));
  t.fill(value);
  return t;
}

Tensor Tensor::from(Shape s, const std::vector<float>& values) {
  Tensor t = empty(std::move(s));
  if (static_cast<int64_t>(values.size()) != t.size())
    throw std::invalid_argument("Tensor::from: " + std::to_string(values.size()) +
                                " values for shape " + to_string(t.shape_));
  if (!values.empty()) std::memcpy(t.data_, values.data(), values.size() * sizeof(float));
  return t;
}

Tensor Tensor::view(float* data, Shape s) {
  Tensor t;
  t.shape_ = std::move(s);
  t.data_ = data;
  return t;
}

int Tensor::dim(int i) const {
  const int r = rank();
  const int j = i < 0 ? i + r : i;
  if (j < 0 || j >= r)
    throw std::out_of_range("dim " + std::to_string(i) + " of shape " + to_string(shape_));
  return shape_[static_cast<size_t>(j)];
}

Tensor Tensor::reshaped(Shape s) const {
  if (numel(s) != size())
    throw std::invalid_argument("reshape " + to_string(shape_) + " -> " + to_string(s));
  Tensor t = *this;
  t.shape_ = std::move(s);
  return t;
}

Tensor Tensor::clone() const {
  Tensor t = empty(shape_);
  if (size() > 0) std::memcpy(t.data_, data_, static_cast<size_t>(size()) * sizeof(float));
  return t;
}

void Tensor::fill(float value) {
  for (int64_t i = 0, n = size(); i < n; ++i) data_[i] = value;
}

void check_shape(const Tensor& t, const Shape& s, const char* what) {
  if (t.shape() != s)
    throw std::invalid_argument(std::string(what) + ": expected shape " + to_string(s) + ", got " +
                                to_string(t.shape()));
}

}  // namespace laof::nn
