#pragma once
// The coordinator's side of the sharded reduction (a training job with reduce_ranges R > 1,
// issue 14; the owners' side is workers/range_owner.h). The coordinator never holds a
// gradient: per step it receives each shard's statistics and metrics (ShardedStep) and each
// range owner's sum of squares S_r, combines the sums in range order into the global norm
// (nn/optim/clip.h: the bits do not depend on who owns what) and tells the owners to apply
// the step. It holds the parameters and AdamW moments only as of the last state the owners
// sent (at checkpoint steps and at the end), and hands them to new owners.
//
// Owners: range r goes to workers[r % n] of the job's workers in id order when ownership is
// given out (seed: own_ranges with the ranges, then each range's state on laof_params, in a
// new epoch -- a fresh attempt number). Reports of another epoch are ignored.
#include <cstdint>
#include <string>
#include <vector>

#include "coordinator/job_driver.h"
#include "nn/optim/ranges.h"
#include "transport/wire.h"

namespace laof::service {

class RangeOwners {
 public:
  RangeOwners() = default;
  RangeOwners(int ranges, int64_t param_floats);

  bool seeded() const { return !owners_.empty(); }
  int64_t epoch() const { return epoch_; }
  const std::vector<std::string>& owners() const { return owners_; }
  const std::vector<nn::FlatRange>& spans() const { return spans_; }
  bool owns(const std::string& worker) const;
  // Gives out the ranges to `workers` (non-empty) in a new epoch, with the state after `step`
  // steps (params, AdamW m and v: the whole buffers). Returns the workers whose send threw;
  // then nothing is seeded.
  std::vector<std::string> seed(const std::vector<std::string>& workers, const std::string& job_id,
                                const std::string& spec_text, int64_t step, const float* params,
                                const float* m, const float* v, Outbox& out);
  // Forgets the owners (a rollback); the next seed() tells those it does not pick again to
  // release their ranges.
  void clear();

  // Step `step` begins: forget the sums.
  void begin_step(int64_t step);
  // An owner's report (c.range >= 0). Returns true when this report completed the step's sums.
  // Throws std::runtime_error naming the problem for a report that does not fit.
  bool on_report(const ChunkView& c);
  bool sums_complete() const { return have_sums_ == static_cast<int>(spans_.size()); }
  float norm() const;                             // requires sums_complete()
  std::vector<std::string> missing_sums() const;  // the owners of the ranges without one, sorted
  // apply_ranges to every owner. Returns the workers whose send threw.
  std::vector<std::string> apply(const std::string& job_id, int64_t step, float norm, Outbox& out);
  // release_ranges to every owner (the job is over); errors are ignored.
  void release(const std::string& job_id, Outbox& out);

  // The state the owners sent after `state_step()` steps, once every range's is in (-1: none
  // complete since the last take). Copies it into the whole buffers.
  int64_t state_step() const { return complete_state_; }
  void take_state(float* params, float* m, float* v);

  uint64_t bytes_out() const { return bytes_out_; }

 private:
  // One command of `kind` to each of `owners` (range r's owner of `epoch`) but those in
  // `skip`, naming its ranges; returns the workers whose send threw.
  std::vector<std::string> command(TaskKind kind, const std::vector<std::string>& owners,
                                   int64_t epoch, const std::string& job_id, int64_t step,
                                   float norm, Outbox& out,
                                   const std::vector<std::string>& skip = {});

  std::vector<nn::FlatRange> spans_;
  int64_t params_ = 0;
  std::vector<std::string> owners_;
  int64_t epoch_ = 0, step_ = -1;
  std::vector<std::string> stale_owners_;  // of the epoch clear() ended
  int64_t stale_epoch_ = 0;
  std::vector<double> sums_;
  std::vector<bool> have_;
  int have_sums_ = 0;
  // States being received, for one step at a time.
  int64_t state_step_ = -1, complete_state_ = -1;
  std::vector<TensorAssembly> states_;
  uint64_t bytes_out_ = 0;  // the states handed over
};

}  // namespace laof::service
