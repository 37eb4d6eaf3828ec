#pragma once
// The fuzz targets: one function per input the service reads from outside, each taking raw
// bytes. Each returns 0 and must never crash, hang, leak or throw anything but the reader's
// documented std::exception for any input. The same functions are run by libFuzzer
// (libfuzzer/, one binary per target, built with clang -fsanitize=fuzzer,address,undefined)
// and by the GoogleTest replay of every checked-in input under corpus/<target>/
// (regression_test.cpp, built with the normal compiler).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <ostream>
#include <string>
#include <vector>

namespace laof::fuzz {

// Job spec text: jobs::parse_spec, jobs::training_setup, and the spec_text round trip.
int job_spec(const uint8_t* data, size_t size);
// HDF5 trajectory files: data::TrajectoryFileReader (inspect_all, read, read_frames) on a file
// whose structure the bytes choose (trajectory), or on the bytes themselves (trajectory_raw,
// which mostly exercises libhdf5's parser and is not run in CI: README).
int trajectory(const uint8_t* data, size_t size);
int trajectory_raw(const uint8_t* data, size_t size);
// Checkpoint file: nn::decode_safetensors and nn::load_checkpoint against a small store.
int checkpoint(const uint8_t* data, size_t size);
// DDS samples: every wire type built from the bytes, from_wire + validate, and the tensor
// assembly as the coordinator and the workers run it.
int wire(const uint8_t* data, size_t size);

struct Target {
  const char* name;
  int (*fn)(const uint8_t*, size_t);
};
inline void PrintTo(const Target& t, std::ostream* os) {  // gtest's name for a parameter
  *os << t.name;
}
inline constexpr Target kTargets[] = {{"job_spec", job_spec},
                                      {"trajectory", trajectory},
                                      {"trajectory_raw", trajectory_raw},
                                      {"checkpoint", checkpoint},
                                      {"wire", wire}};

// Consumes fuzz bytes front to back; past the end every read yields zeros / empty.
class Bytes {
 public:
  Bytes(const uint8_t* data, size_t size) : p_(data), n_(size) {}
  size_t left() const { return n_; }
  template <typename T>
  T take() {
    T v{};
    const size_t k = sizeof(T) < n_ ? sizeof(T) : n_;
    if (k > 0) std::memcpy(&v, p_, k);
    p_ += k;
    n_ -= k;
    return v;
  }
  bool flag() { return (take<uint8_t>() & 1) != 0; }
  // A value in [0, bound] (bound + 1 distinct values).
  uint64_t upto(uint64_t bound) {
    const uint64_t v = take<uint64_t>();
    return bound == UINT64_MAX ? v : v % (bound + 1);
  }
  // A string of at most max_len bytes (length from one byte, so short strings are common).
  std::string str(size_t max_len) {
    size_t len = take<uint8_t>();
    if (len == 255) len = take<uint32_t>();
    if (len > max_len) len = max_len;
    if (len > n_) len = n_;
    std::string s(reinterpret_cast<const char*>(p_), len);
    p_ += len;
    n_ -= len;
    return s;
  }
  std::vector<uint8_t> rest() {
    std::vector<uint8_t> v(p_, p_ + n_);
    p_ += n_;
    n_ = 0;
    return v;
  }

 private:
  const uint8_t* p_;
  size_t n_;
};

}  // namespace laof::fuzz
