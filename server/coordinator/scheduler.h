#pragma once
// Generic task scheduling: a task is (job, kind, index); the scheduler of one job hands its
// pending task indices to live workers, tracks which worker holds which task, returns a lost
// worker's tasks to the pending set and says which workers a late batch waits for.
//
// Policy: pending tasks in index order, each to the live worker with the smallest
// (load + 1) / capacity (ties: worker id). Which worker computes a task never changes its
// result (DEVELOPERS.md), so the policy only affects speed.
#include <cstdint>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace laof::service {

struct WorkerSlot {
  std::string id;
  int capacity = 1;
};

class Scheduler {
 public:
  void add(const std::vector<int64_t>& tasks);  // new pending tasks (already known ones ignored)
  // Assigns every pending task to one of `live` (none if `live` is empty).
  std::map<std::string, std::vector<int64_t>> assign(const std::vector<WorkerSlot>& live);
  // Marks a task done; false if it is unknown or was already done (duplicate result).
  bool complete(int64_t task);
  // The worker's in-flight tasks go back to pending; returns them.
  std::vector<int64_t> lost(const std::string& worker);
  std::vector<std::string> waiting_for() const;  // workers holding in-flight tasks, sorted
  bool idle() const { return pending_.empty() && in_flight_.empty(); }
  size_t pending() const { return pending_.size(); }
  size_t in_flight() const { return in_flight_.size(); }
  size_t done() const { return done_.size(); }
  bool is_done(int64_t task) const { return done_.count(task) > 0; }
  void clear();

 private:
  std::set<int64_t> pending_;
  std::map<int64_t, std::string> in_flight_;
  std::set<int64_t> done_;
};

// Assigns the scheduler's pending tasks to `live` and sends each worker its share through
// `send`. A worker whose send throws gets its tasks back into pending (for the next
// assignment) and the workers after it are still sent theirs. Returns the workers whose send
// threw, with the error.
struct SendFailure {
  std::string worker, error;
};
using SendTasks = std::function<void(const std::string& worker, const std::vector<int64_t>& tasks)>;
std::vector<SendFailure> assign_and_send(Scheduler& s, const std::vector<WorkerSlot>& live,
                                         const SendTasks& send);

}  // namespace laof::service
