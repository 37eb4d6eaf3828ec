#pragma once
// BufferPool: render buffers handed back by a flow job's estimator threads for its reader to
// fill again (job_stages.h), so that a trajectory's obs_render (T*R*R*3 bytes, mostly above
// malloc's mmap threshold) costs no fresh pages and no zeroing. Keeps at most `keep` buffers;
// thread-safe.
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <utility>
#include <vector>

namespace laof::flow::detail {

class BufferPool {
 public:
  explicit BufferPool(size_t keep) : keep_(keep) {}
  // A kept buffer (contents unspecified), or an empty one when none is kept.
  std::vector<uint8_t> take() {
    std::lock_guard<std::mutex> lock(mu_);
    if (free_.empty()) return {};
    std::vector<uint8_t> v = std::move(free_.back());
    free_.pop_back();
    return v;
  }
  // Keeps v for a later take() unless it is empty or `keep` buffers are kept already.
  void give(std::vector<uint8_t> v) {
    if (v.empty()) return;
    std::lock_guard<std::mutex> lock(mu_);
    if (free_.size() < keep_) free_.push_back(std::move(v));
  }

 private:
  size_t keep_;
  std::mutex mu_;
  std::vector<std::vector<uint8_t>> free_;
};

}  // namespace laof::flow::detail
