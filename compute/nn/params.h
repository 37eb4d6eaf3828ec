#pragma once
// Flat-buffer model state.
//
// A model's tensors live in three flat float buffers, each described by a Layout of named slots:
//   params  - trained by the optimizer; a gradient buffer has the same layout, so reducing
//             gradients across micro-shards or workers is one vector sum;
//   buffers - persistent state that is not trained by gradients (BN running mean/var,
//             VQ codebooks and their EMA counts/sums);
//   stats   - per-micro-shard statistics produced by a training forward pass (BN batch moments,
//             VQ code counts and sums). They are summed in shard order like gradients and then
//             folded into `buffers` by the modules' apply-stats hooks (see
//             ParamStore::apply_stats).
// Modules register their slots at construction and keep only the integer ids.
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "nn/tensor.h"

namespace laof::nn {

struct Init {
  enum class Kind { kZeros, kConstant, kUniform, kCopyOf };
  Kind kind = Kind::kZeros;
  float a = 0.f;    // constant value, or uniform bound: U(-a, a)
  int source = -1;  // kCopyOf: slot id in the same layout (must be registered earlier)
  static Init zeros() { return {}; }
  static Init constant(float v) { return {Kind::kConstant, v, -1}; }
  static Init uniform(float bound) { return {Kind::kUniform, bound, -1}; }
  static Init copy_of(int slot) { return {Kind::kCopyOf, 0.f, slot}; }
};

struct Slot {
  std::string name;
  Shape shape;
  int64_t offset = 0;
  int64_t size = 0;
  Init init;
};

// Ordered named slots packed back to back in one flat buffer.
class Layout {
 public:
  int add(const std::string& name, Shape shape, Init init = Init::zeros());
  const Slot& slot(int id) const;
  int find(const std::string& name) const;  // -1 if absent
  int64_t total() const { return total_; }
  int count() const { return static_cast<int>(slots_.size()); }
  const std::vector<Slot>& slots() const { return slots_; }
  // Fills buf[0..total) from each slot's Init; uniform draws use the counter RNG keyed by
  // (seed, layout_tag, FNV-1a of the slot's name), so a slot's values depend only on the seed
  // and its own name: adding a module (e.g. LAOF's flow decoder) leaves every other module's
  // initial weights unchanged, and checkpoints map by name as before.
  void initialize(float* buf, uint64_t seed, uint64_t layout_tag) const;

 private:
  std::vector<Slot> slots_;
  std::map<std::string, int> by_name_;
  int64_t total_ = 0;
};

using ParamId = int;
using BufferId = int;
using StatId = int;

// Apply-stats hook: given the summed stats of `n_shards` shards, update persistent buffers.
using StatsHook = std::function<void(const float* stats_sum, int n_shards, float* buffers)>;

class ParamStore {
 public:
  Layout params;
  Layout buffers;
  Layout stats;

  ParamId add_param(const std::string& name, Shape shape, Init init) {
    return params.add(name, std::move(shape), init);
  }
  BufferId add_buffer(const std::string& name, Shape shape, Init init) {
    return buffers.add(name, std::move(shape), init);
  }
  StatId add_stat(const std::string& name, Shape shape) {
    return stats.add(name, std::move(shape));
  }
  void add_stats_hook(StatsHook hook) { hooks_.push_back(std::move(hook)); }

  std::vector<float> init_params(uint64_t seed) const;
  std::vector<float> init_buffers(uint64_t seed) const;
  // Folds reduced statistics into buffers (all hooks, in registration order).
  void apply_stats(const float* stats_sum, int n_shards, float* buffer_values) const;

 private:
  std::vector<StatsHook> hooks_;
};

}  // namespace laof::nn
