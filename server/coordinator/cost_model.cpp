#include "coordinator/cost_model.h"

#include <algorithm>

namespace laof::service {

StepTraffic star_traffic(int workers, int micro_shards, uint64_t param_floats,
                         uint64_t result_floats) {
  StepTraffic t;
  if (workers <= 0 || micro_shards <= 0) return t;
  const auto used = static_cast<uint64_t>(std::min(workers, micro_shards));
  const auto m = static_cast<uint64_t>(micro_shards);
  t.coord_out = used * param_floats * 4;
  t.coord_in = m * result_floats * 4;
  t.worker_in = param_floats * 4;
  t.worker_out = static_cast<uint64_t>(shard_waves(micro_shards, workers)) * result_floats * 4;
  return t;
}

StepTraffic sharded_traffic(int workers, int micro_shards, int ranges, uint64_t param_floats,
                            uint64_t buffer_floats, uint64_t stats_floats, bool multicast) {
  StepTraffic t;
  if (workers <= 0 || micro_shards <= 0 || ranges <= 0) return t;
  const auto w = static_cast<uint64_t>(workers), m = static_cast<uint64_t>(micro_shards),
             r = static_cast<uint64_t>(ranges);
  const uint64_t used = std::min(w, m);
  const uint64_t k = (r + w - 1) / w, s = (m + w - 1) / w;  // its ranges, its shards
  const uint64_t mine = std::min(param_floats, k * param_floats / r);
  t.coord_out = used * buffer_floats * 4;
  t.coord_in = m * stats_floats * 4;
  t.worker_out = (s * (param_floats - mine + stats_floats) + mine * (multicast ? 1 : w - 1)) * 4;
  t.worker_in = ((m - std::min(m, s)) * mine + (param_floats - mine) + buffer_floats) * 4;
  return t;
}

uint64_t busiest_bytes(const StepTraffic& t) {
  return std::max(t.coord_in + t.coord_out, t.worker_in + t.worker_out);
}

uint64_t busiest_direction(const StepTraffic& t) {
  return t.coord_in + t.coord_out >= t.worker_in + t.worker_out
             ? std::max(t.coord_in, t.coord_out)
             : std::max(t.worker_in, t.worker_out);
}

int shard_waves(int shards, int parallel) {
  const int p = std::max(1, parallel);
  return shards <= 0 ? 0 : (shards + p - 1) / p;
}

CostModel fit_cost_model(const std::vector<CostSample>& runs) {
  CostModel m;
  if (runs.empty()) return m;
  const CostSample* base = &runs[0];
  for (const CostSample& r : runs)
    if (r.workers < base->workers) base = &r;
  m.shard_ms = base->shard_ms;
  m.aggregate_ms = base->aggregate_ms;
  double rb = 0.0, bb = 0.0;
  for (const CostSample& r : runs) {
    const double b = static_cast<double>(
        busiest_bytes(StepTraffic{r.coord_in, r.coord_out, r.worker_in, r.worker_out}));
    const double resid =
        r.step_ms - shard_waves(r.micro_shards, r.parallel) * m.shard_ms - m.aggregate_ms;
    rb += resid * b;
    bb += b * b;
  }
  m.ms_per_byte = bb > 0 ? std::max(0.0, rb / bb) : 0.0;
  return m;
}

double predict_step_ms(const CostModel& m, const StepTraffic& t, int waves,
                       double link_bytes_per_s) {
  double ms =
      waves * m.shard_ms + m.aggregate_ms + static_cast<double>(busiest_bytes(t)) * m.ms_per_byte;
  if (link_bytes_per_s > 0)
    ms += 1e3 * static_cast<double>(busiest_direction(t)) / link_bytes_per_s;
  return ms;
}

}  // namespace laof::service
