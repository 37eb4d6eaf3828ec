#pragma once
// The ranges of the flat parameters a worker owns, in training jobs with reduce_ranges R > 1
// (issue 14: the coordinator leaves the data path). Per step t of such a job:
//   1. each worker that computes a shard sends range r of the shard's gradient to r's owner
//      (laof_grad_range, partition "<ns>.w.<owner>");
//   2. the owner folds the M shards' slices in shard order (ShardReducer: bitwise the sum one
//      process computes) and reports the range's sum of squares S_r to the coordinator
//      (laof_shard_result, task kRangeSumTask, metrics[0] = S_r);
//   3. the coordinator combines the R sums in range order into the global norm
//      (nn/optim/clip.h) and tells each owner to apply step t (apply_ranges, grad_norm);
//   4. the owner clips and steps its range (nn::RangeOptimizer: Trainer::apply's floats),
//      sends the range's state to the coordinator when step t + 1 is a checkpoint or the last
//      one (task kRangeStateTask: params | AdamW m | v), then publishes the range's new
//      parameters (laof_param_range, keyed per chunk and transient-local) for every worker;
//      after the last step it sends the state and forgets the range instead.
// The owner holds each owned range's parameters and AdamW moments. The coordinator hands them
// over (own_ranges, then the state on laof_params with `range` set) when ownership starts or
// moves; it moves only in a new epoch (after an owner was lost the job rolls back to its last
// checkpoint and replays, so the bits are the same). Whatever belongs to another epoch than
// the range's current one is dropped. Single-threaded: called from the worker's loop.
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "nn/optim/range_optimizer.h"
#include "nn/optim/schedule.h"
#include "transport/reducer.h"
#include "transport/task_ids.h"
#include "transport/wire.h"

namespace laof::service {

class RangeOwner {
 public:
  using Parts = std::vector<std::pair<const float*, uint64_t>>;
  using Send = std::function<void(const TensorHeader&, const Parts&)>;
  // Frees the published copies of (job, range, epoch) of `floats` floats (dispose_range).
  using Unpublish =
      std::function<void(const std::string& job, int range, int64_t epoch, uint64_t floats)>;
  // to_coordinator: laof_shard_result; publish: laof_param_range (this worker's partition).
  RangeOwner(std::string self, Send to_coordinator, Send publish, Unpublish unpublish);

  // own_ranges, apply_ranges, release_ranges (validated: every range named is this worker's).
  // Throws std::runtime_error naming the job and range for a command that does not fit.
  void on_command(const AssignMsg& a);
  // A chunk of a range's state for its new owner (laof_params, range >= 0).
  void on_state(const ChunkView& c);
  // A chunk of a shard's gradient slice (laof_grad_range).
  void on_slice(const ChunkView& c);
  // Ranges held (active or awaiting their state).
  size_t ranges() const { return ranges_.size(); }

 private:
  struct Range {
    std::string job;
    int index = 0;
    int64_t epoch = 0;
    nn::FlatRange span;
    int n_shards = 0;
    float clip_norm = 0.f;
    nn::LrSchedule schedule;
    int64_t checkpoint_every = 0, total_steps = 0;
    nn::AdamWConfig adamw;
    int64_t step = 0;                          // the steps the range's parameters have taken
    std::unique_ptr<TensorAssembly> incoming;  // the handed-over state, until complete
    bool active = false;
    nn::RangeOptimizer opt;
    ShardReducer reducer;
    std::map<std::pair<int64_t, std::string>, TensorAssembly> slices;  // (task, sender)
  };
  Range* find(const std::string& job, int64_t range, int64_t epoch);
  // Takes the handed-over state once it is complete: the range is active and published.
  void activate_if_complete(Range& r);
  void publish(Range& r);
  void send_state(Range& r);
  // Forgets the range, unpublishing its parameters if they were published.
  std::map<std::pair<std::string, int>, Range>::iterator drop(
      std::map<std::pair<std::string, int>, Range>::iterator it);

  std::string self_;
  Send to_coordinator_, publish_;
  Unpublish unpublish_;
  std::map<std::pair<std::string, int>, Range> ranges_;  // (job, range)
  // State chunks that came before their own_ranges (another topic: DDS does not order the
  // two), by (job, range, epoch); at most kEarly of them.
  static constexpr size_t kEarly = 64;
  std::map<std::tuple<std::string, int, int64_t>, std::pair<int64_t, TensorAssembly>> early_;
};

}  // namespace laof::service
