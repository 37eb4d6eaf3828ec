#pragma once
// WorkQueue<T>: the blocking FIFO between the stages of a flow job (job_stages.h). A capacity
// bounds how far a producer runs ahead (0 = unbounded). close() wakes every waiter; pop() then
// drains what is left and returns false once the queue is empty.
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <mutex>
#include <utility>

namespace laof::flow::detail {

template <typename T>
class WorkQueue {
 public:
  explicit WorkQueue(size_t capacity = 0) : cap_(capacity) {}
  // Waits while the queue is full (and not closed).
  void push(T v) {
    std::unique_lock<std::mutex> lock(mu_);
    not_full_.wait(lock, [&] { return closed_ || cap_ == 0 || q_.size() < cap_; });
    q_.push_back(std::move(v));
    not_empty_.notify_one();
  }
  // Pushes only when there is room (never waits); false (v untouched) when full or closed.
  bool try_push(T& v) {
    std::lock_guard<std::mutex> lock(mu_);
    if (closed_ || (cap_ != 0 && q_.size() >= cap_)) return false;
    q_.push_back(std::move(v));
    not_empty_.notify_one();
    return true;
  }
  // Waits for an element; false when the queue is closed and empty.
  bool pop(T& out) {
    std::unique_lock<std::mutex> lock(mu_);
    not_empty_.wait(lock, [&] { return closed_ || !q_.empty(); });
    if (q_.empty()) return false;
    out = std::move(q_.front());
    q_.pop_front();
    not_full_.notify_one();
    return true;
  }
  void close() {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
    not_empty_.notify_all();
    not_full_.notify_all();
  }

 private:
  size_t cap_;
  std::deque<T> q_;
  std::mutex mu_;
  std::condition_variable not_empty_, not_full_;
  bool closed_ = false;
};

}  // namespace laof::flow::detail
