#pragma once
// A per-byte model of a training step's time, in the star topology (every tensor goes through
// the coordinator) and with the sharded reduction (reduce_ranges, issue 14), fitted from `laof
// bench service` runs on loopback and used to predict larger pools on real links. Pure
// functions: explicit numbers in and out.
//
// Traffic per step (star_traffic), exact for the static split of coordinator/scheduler.h with
// workers of equal capacity: the coordinator sends the parameters (params | buffers) once to
// each of the min(W, M) workers that hold a shard, and receives every shard's result
// (grads | stats); the busiest worker receives the parameters once and sends ceil(M / W)
// results.
//
// Traffic per step with the sharded reduction (sharded_traffic), R ranges of about P / R
// floats, range r owned by worker r % W, shards split evenly, steady state (the one-off
// hand-over of the ranges' states and the states at checkpoints are not in it): the
// coordinator sends the buffers to each worker with a shard and receives each shard's
// statistics; the busiest worker (k = ceil(R / W) ranges, s = ceil(M / W) shards) sends per
// shard the ranges it does not own (P - k P / R) and the statistics, and its ranges' new
// parameters to the W - 1 others (once with multicast); it receives its ranges' slices from
// the M - s shards computed elsewhere, the other ranges' parameters and the buffers.
//
// Step time (predict_step_ms), on the busiest process's bytes b = max(coord_in + coord_out,
// worker_in + worker_out) (the coordinator in the star, a worker with ranges):
//   step_ms = waves * shard_ms + aggregate_ms
//           + b * ms_per_byte                         (software cost per byte moved: DDS,
//                                                      copies, reduction)
//           + max(its in, its out) / link             (its link, full duplex)
//   waves = ceil(M / parallel shards)
// fit_cost_model takes shard_ms and aggregate_ms (reduction + optimizer step) from the run with
// the fewest workers (the least contended on a shared host) and fits ms_per_byte by least
// squares through the origin on the residuals r_i = step_ms_i - waves_i * shard_ms -
// aggregate_ms over all runs (loopback: the wire is a memory copy, inside ms_per_byte).
#include <cstdint>
#include <vector>

namespace laof::service {

struct StepTraffic {
  uint64_t coord_in = 0, coord_out = 0;    // bytes per step
  uint64_t worker_in = 0, worker_out = 0;  // the busiest worker, bytes per step
};
// param_floats: params + buffers (what a worker is sent); result_floats: grads + stats (what a
// shard sends back).
StepTraffic star_traffic(int workers, int micro_shards, uint64_t param_floats,
                         uint64_t result_floats);
StepTraffic sharded_traffic(int workers, int micro_shards, int ranges, uint64_t param_floats,
                            uint64_t buffer_floats, uint64_t stats_floats, bool multicast);
// The busiest process's bytes moved (in + out) and its larger direction.
uint64_t busiest_bytes(const StepTraffic& t);
uint64_t busiest_direction(const StepTraffic& t);

struct CostSample {
  int workers = 0, micro_shards = 0;
  int parallel = 1;  // shards computed at once on the measuring host
  double step_ms = 0.0, shard_ms = 0.0, aggregate_ms = 0.0;
  uint64_t coord_in = 0, coord_out = 0;    // bytes per step
  uint64_t worker_in = 0, worker_out = 0;  // the busiest worker, bytes per step
};
struct CostModel {
  double shard_ms = 0.0, aggregate_ms = 0.0, ms_per_byte = 0.0;
};
CostModel fit_cost_model(const std::vector<CostSample>& runs);
// ceil(shards / max(1, parallel))
int shard_waves(int shards, int parallel);
// link_bytes_per_s <= 0: no link term (loopback, as fitted).
double predict_step_ms(const CostModel& m, const StepTraffic& t, int waves,
                       double link_bytes_per_s);

}  // namespace laof::service
