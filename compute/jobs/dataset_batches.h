#pragma once
// The data of a job that trains on a dataset directory (data/dataset.h).
//
//   pools     all       every window of the train split
//             labelled  the labelled subset: train trajectories taken in the order of a
//                       permutation drawn from CounterRng(data_seed, {"labelled"}) until they
//                       hold at least ceil(action_ratio * |all|) windows (so the subset is
//                       chosen by trajectory and is never empty when action_ratio > 0)
//             test      every window of the test split (probes)
//   batch(step, shard, n)  the stage-1 micro-batch: for the *_action methods even steps draw
//                       from `labelled` (Batch::labelled = true), odd steps from `all`; at
//                       action_ratio 1 and for `supervised` every step draws from `labelled`;
//                       every other method draws from `all`. Windows: WindowReader::choose(step,
//                       shard, n), uniform with replacement, CounterRng(seed of the pool,
//                       {step, 0, shard}) - the same on every machine and worker.
//   draw(pool, step, stream, n)  the same for any pool and stream (stages 2, 3, probes).
// Split: a dataset without trajectories in the test split is split in memory by whole
// trajectories when data.test_fraction > 0 (data::split_by_trajectory, the same split as
// `laof dataset split`); with a test split already there, data.test_fraction is an error.
// Actions: discrete datasets get their action count from data::resolve_action_count
// (model.num_actions, the dataset's num_actions, the task's, else the largest label + 1 over
// the train and test splits); every label is checked against it when the data is opened.
// Pixels become float uint8 / 255 - 0.5, NCHW [n, 3, S, S]; the flow target is the job's
// flow field (obs_sam or obs_of), required in every training file when the method has a flow
// loss. Thread-safe: reads are serialised by a mutex (they are small next to a gradient).
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "data/action_count.h"
#include "data/dataset.h"
#include "data/window_reader.h"
#include "jobs/job_spec.h"

namespace laof::jobs {

enum class Pool { kAll, kLabelled, kTest };

class BatchData {
 public:
  // Opens the dataset; throws std::runtime_error / std::invalid_argument naming the directory,
  // the split or the field that is missing or of the wrong shape.
  explicit BatchData(const TrainingSetup& s);
  ~BatchData();

  // `s` with the dataset's action space (num_actions or action_dim) filled in.
  TrainingSetup resolved(const TrainingSetup& s) const;
  methods::BatchSource source();  // batch(), for the Trainer (refers to this object)
  methods::Batch batch(int64_t step, int shard, int n);
  methods::Batch draw(Pool pool, uint64_t step, uint64_t stream, int n);
  methods::Batch read(Pool pool, const std::vector<data::Window>& windows);
  std::vector<data::Window> choose(Pool pool, uint64_t step, uint64_t stream, int n) const;
  // Every window of the pool in order when it has at most `max`; otherwise `max` of them
  // drawn with choose(pool, 0, stream, max).
  std::vector<data::Window> windows_up_to(Pool pool, int64_t max, uint64_t stream) const;

  // Every window of the pool in window order when max is 0 or at least its size; otherwise
  // `max` distinct windows drawn without replacement (CounterRng(stream)), in window order.
  std::vector<data::Window> distinct_windows(Pool pool, int64_t max, uint64_t stream) const;
  // The probe's fit windows (Pool::kAll): the windows of training trajectories outside the
  // labelled subset (every training window when the subset holds every trajectory that has
  // a window, as at action_ratio 1), at most `max` of them drawn without replacement, in window
  // order.
  std::vector<data::Window> probe_fit_windows(int64_t max, uint64_t stream) const;

  const data::Dataset& dataset() const { return *ds_; }
  int64_t windows(Pool pool) const;
  // Indices into dataset().trajectories(train split) of the labelled subset.
  const std::vector<size_t>& labelled_trajectories() const { return labelled_; }
  bool discrete() const { return action_dim_ == 0; }
  // The distinct instructions of the training trajectories, sorted (empty for tasks without
  // instructions); Batch::instruction holds indices into it, -1 for an instruction not in it.
  const std::vector<std::string>& instructions() const { return instructions_; }
  int action_dim() const { return action_dim_; }
  // Discrete datasets: the action count and where it came from (count 0 when continuous).
  const data::ActionCount& action_count() const { return actions_; }

 private:
  // The pool's reader; choose() and window_at() are const, read() goes through mu_.
  data::WindowReader& reader(Pool pool) const;

  TrainingSetup setup_;
  bool alternate_ = false;     // *_action: even steps labelled
  bool all_labelled_ = false;  // supervised, or *_action at action_ratio 1: every step labelled
  bool test_flow_ = false;     // test windows carry the flow too (an IDM that reads it: laof_ae)
  std::unique_ptr<data::Dataset> ds_;
  std::unique_ptr<data::WindowReader> all_, labelled_reader_, test_;
  std::vector<size_t> labelled_;
  std::vector<std::string> instructions_;
  int action_dim_ = 0;
  data::ActionCount actions_;
  std::mutex mu_;
};

// The labelled subset rule above, on trajectory window counts (exposed for tests).
std::vector<size_t> choose_labelled(const std::vector<int64_t>& windows_per_trajectory,
                                    double ratio, uint64_t seed);

}  // namespace laof::jobs
