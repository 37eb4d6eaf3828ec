// The worker's side of the sharded reduction that is not the range owner's (range_owner.h):
// the ranges' parameters as their owners publish them, when an assignment's are all in, and
// the writers that send gradient slices to the owners.
#include <spdlog/spdlog.h>

#include <thread>

#include "nn/optim/ranges.h"
#include "worker.h"

namespace laof::service {
namespace {
using Clock = std::chrono::steady_clock;
}  // namespace

RangeOwner Worker::make_owner() {
  return RangeOwner(
      opt_.id,
      [this](const TensorHeader& h, const RangeOwner::Parts& parts) {
        write_tensor(result_writer_, h, parts);
        uint64_t floats = 0;
        for (const auto& p : parts) floats += p.second;
        count_bytes_out(floats * sizeof(float));
      },
      [this](const TensorHeader& h, const RangeOwner::Parts& parts) {
        write_range_tensor(param_range_writer_, h, parts);
        // Every other matched reader (this worker's own reader is in-process) gets a copy.
        dds_publication_matched_status_t m{};
        dds_get_publication_matched_status(param_range_writer_.get(), &m);
        uint64_t floats = 0;
        for (const auto& p : parts) floats += p.second;
        const uint64_t readers = m.current_count > 0 ? m.current_count - 1 : 0;
        count_bytes_out(readers * floats * sizeof(float));
      },
      [this](const std::string& job, int range, int64_t epoch, uint64_t floats) {
        dispose_range(param_range_writer_, job, range, epoch, chunks_for(floats));
      });
}

void Worker::on_param_range(const ChunkView& c) {
  if (!check_id(c.job_id, "job id").empty() || !check_id(c.worker_id, "owner id").empty()) return;
  if (c.range < 0 || c.range >= static_cast<int32_t>(kMaxRanges)) return;
  if (c.total_floats == 0 || c.total_floats > kMaxTensorFloats) return;
  if (auto e = validate(c, c.total_floats); !e.empty()) {
    spdlog::warn("range parameter chunk from {} dropped: {}", c.worker_id, e);
    return;
  }
  // Only the newest parameters of a range are kept: a later epoch, or a later step of one.
  const auto key = std::make_pair(c.job_id, static_cast<int>(c.range));
  auto it = peer_params_.find(key);
  if (it != peer_params_.end()) {
    const PeerRange& p = it->second;
    if (c.attempt < p.epoch || (c.attempt == p.epoch && c.step < p.step)) return;
    if (c.attempt != p.epoch || c.step != p.step || p.tensor.total() != c.total_floats)
      peer_params_.erase(it), it = peer_params_.end();
  }
  if (it == peer_params_.end()) {
    if (peer_params_.size() >= 4 * kMaxRanges) peer_params_.erase(peer_params_.begin());
    it = peer_params_.emplace(key, PeerRange{c.attempt, c.step, TensorAssembly(c.total_floats)})
             .first;
  }
  if (it->second.tensor.add(c) && c.worker_id != opt_.id) count_bytes_in(c.n * sizeof(float));
}

Worker::RangeParams Worker::range_params(const AssignMsg& a) const {
  bool ready = true;
  for (size_t r = 0; r < a.owners.size(); ++r) {
    auto it = peer_params_.find({a.job_id, static_cast<int>(r)});
    if (it == peer_params_.end()) {
      ready = false;
      continue;
    }
    const PeerRange& p = it->second;
    if (p.epoch > a.epoch || (p.epoch == a.epoch && p.step > a.step))
      return RangeParams::kSuperseded;
    if (p.epoch != a.epoch || p.step != a.step || !p.tensor.complete()) ready = false;
  }
  if (a.buffer_floats > 0) {
    auto it = incoming_.find(std::make_tuple(a.job_id, a.step, a.attempt));
    if (it == incoming_.end() || !it->second.tensor.complete()) ready = false;
  }
  return ready ? RangeParams::kReady : RangeParams::kWait;
}

std::vector<float> Worker::gather_range_params(const AssignMsg& a,
                                               const std::vector<float>& buffers) {
  const std::vector<nn::FlatRange> spans =
      nn::flat_ranges(static_cast<int64_t>(a.param_floats), static_cast<int>(a.owners.size()));
  std::vector<float> t;
  t.reserve(a.param_floats + buffers.size());
  for (size_t r = 0; r < spans.size(); ++r) {
    const std::vector<float>& x = peer_params_.at({a.job_id, static_cast<int>(r)}).tensor.data();
    if (static_cast<int64_t>(x.size()) != spans[r].size())
      throw std::runtime_error("range " + std::to_string(r) + " of job " + a.job_id + " from " +
                               a.owners[r] + " has " + std::to_string(x.size()) +
                               " floats, expected " + std::to_string(spans[r].size()));
    t.insert(t.end(), x.begin(), x.end());
  }
  t.insert(t.end(), buffers.begin(), buffers.end());
  return t;
}

const Entity& Worker::grad_writer(const std::string& owner) {
  auto it = grad_writers_.find(owner);
  if (it == grad_writers_.end()) {
    GradWriter g;
    g.publisher = make_publisher(participant_, worker_partition(args_.ns, owner));
    g.writer = make_writer(g.publisher.get(), topics_.grad_range, Profile::kBulk);
    it = grad_writers_.emplace(owner, std::move(g)).first;
  }
  // A volatile writer drops what it writes before the owner's reader has matched it.
  const auto deadline = Clock::now() + std::chrono::seconds(10);
  for (;;) {
    dds_publication_matched_status_t m{};
    dds_get_publication_matched_status(it->second.writer.get(), &m);
    if (m.current_count > 0) return it->second.writer;
    if (Clock::now() > deadline) {
      grad_writers_.erase(it);
      throw std::runtime_error("range owner " + owner +
                               " did not match this worker's gradient writer within 10 s");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

}  // namespace laof::service
