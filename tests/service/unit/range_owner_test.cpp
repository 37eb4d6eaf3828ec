// The sharded reduction's protocol without DDS (issue 14): the coordinator's RangeOwners and
// two workers' RangeOwners wired by an in-process outbox, fed shard gradients of a real
// Trainer with slices out of order and repeated. The owners' published parameters and the
// states they send back must be bitwise those of Trainer::step with the same reduce_ranges.
#include "range_owner.h"

#include <gtest/gtest.h>

#include <cstring>
#include <map>
#include <memory>

#include "common/tiny_model.h"
#include "coordinator/range_owners.h"
#include "methods/synthetic.h"
#include "methods/trainer.h"
#include "transport/task_ids.h"

namespace laof::service {
namespace {

// A tensor as the chunks write_tensor would send (their data kept alive here).
struct Sent {
  TensorHeader h;
  std::vector<float> data;
  std::vector<ChunkView> chunks() const {
    std::vector<ChunkView> v;
    const uint32_t n = chunks_for(data.size());
    for (uint32_t i = 0; i < n; ++i) {
      ChunkView c;
      c.job_id = h.job_id;
      c.worker_id = h.worker_id;
      c.step = h.step;
      c.attempt = h.attempt;
      c.task = h.task;
      c.range = h.range;
      c.chunk = i;
      c.n_chunks = n;
      c.offset = uint64_t{i} * kChunkFloats;
      c.total_floats = data.size();
      c.n = std::min<uint64_t>(kChunkFloats, data.size() - c.offset);
      c.data = data.data() + c.offset;
      if (i == 0) c.metrics = h.metrics;
      v.push_back(c);
    }
    return v;
  }
};
Sent sent(const TensorHeader& h, const RangeOwner::Parts& parts) {
  Sent s{h, {}};
  for (const auto& [p, n] : parts) s.data.insert(s.data.end(), p, p + n);
  return s;
}

// The coordinator's outbox: commands and states go straight to the workers' owners.
struct Pool : Outbox {
  std::map<std::string, std::unique_ptr<RangeOwner>> owner;
  std::vector<Sent> to_coordinator;
  std::map<std::pair<int, int64_t>, std::vector<float>> published;  // (range, step)
  std::vector<std::string> unpublished;
  int64_t attempt = 100;
  void add(const std::string& id) {
    owner[id] = std::make_unique<RangeOwner>(
        id,
        [this](const TensorHeader& h, const RangeOwner::Parts& p) {
          to_coordinator.push_back(sent(h, p));
        },
        [this](const TensorHeader& h, const RangeOwner::Parts& p) {
          published[{h.range, h.step}] = sent(h, p).data;
        },
        [this, id](const std::string& job, int r, int64_t, uint64_t) {
          unpublished.push_back(id + ":" + job + ":" + std::to_string(r));
        });
  }
  void send_assign(const std::string& w, const AssignMsg& a) override {
    owner.at(w)->on_command(a);
  }
  void send_tensor(const std::string& w, const TensorHeader& h,
                   const std::vector<std::pair<const float*, uint64_t>>& parts) override {
    const Sent s = sent(h, parts);
    for (const ChunkView& c : s.chunks()) owner.at(w)->on_state(c);
  }
  int64_t next_attempt() override { return ++attempt; }
};

bool same(const float* a, const float* b, size_t n) {
  return std::memcmp(a, b, n * sizeof(float)) == 0;
}

methods::TrainConfig config() {
  methods::TrainConfig t;
  t.batch_size = 12;
  t.micro_shards = 3;
  t.threads = 1;
  t.seed = 9;
  t.reduce_ranges = 3;
  t.clip_norm = 0.05f;  // every step clips: the combined norm's bits matter
  t.schedule = nn::LrSchedule{1e-3f, 2, 4, 0.1f, 0.1f};
  return t;
}

const char* kSpec =
    "name: \"t\" training { data { synthetic: \"rolling_noise\" } model { method: \"laof\" "
    "image_size: 16 impala_channels: [4, 8, 8] impala_features: 32 unet_base: 4 } "
    "optim { lr: 0.001 warmup_steps: 2 warmup_start_factor: 0.1 end_factor: 0.1 clip_norm: "
    "0.05 } steps: 4 batch_size: 12 micro_shards: 3 seed: 9 reduce_ranges: 3 "
    "checkpoint_every: 2 }";

TEST(RangeOwner, TheProtocolInOneProcessGivesTheTrainersBits) {
  methods::LatentActionModel model(testutil::tiny_model());
  const auto src = methods::rolling_noise(16, 7);
  methods::Trainer reference(model, config(), src), worker(model, config(), src);
  const nn::ParamStore& store = model.store();
  const int64_t P = store.params.total();
  Pool pool;
  pool.add("a");
  pool.add("b");
  RangeOwners coord(3, P);
  const std::vector<float> zeros(static_cast<size_t>(P), 0.f);
  ASSERT_TRUE(coord
                  .seed({"b", "a"}, "j", kSpec, 0, reference.params().data(), zeros.data(),
                        zeros.data(), pool)
                  .empty());
  EXPECT_EQ(coord.owners(), (std::vector<std::string>{"a", "b", "a"}));  // id order, r % 2
  std::vector<float> buffers = reference.buffers();
  for (int64_t step = 0; step < 4; ++step) {
    SCOPED_TRACE(step);
    // The workers' parameters: every range as published for this step.
    std::vector<float> params;
    for (int r = 0; r < 3; ++r) {
      const auto it = pool.published.find({r, step});
      ASSERT_NE(it, pool.published.end()) << "range " << r;
      params.insert(params.end(), it->second.begin(), it->second.end());
    }
    ASSERT_TRUE(same(params.data(), reference.params().data(), params.size()));
    worker.params() = params;
    worker.buffers() = buffers;
    reference.step();
    // Shards 2, 1, 0 (and 1 again), each cut into the three ranges for their owners.
    coord.begin_step(step);
    bool complete = false;
    for (int s : {2, 1, 0, 1}) {
      nn::ShardBuffers g = nn::ShardBuffers::zeros(store, methods::kNumMetrics);
      worker.shard_gradient(step, s, g);
      for (int r = 0; r < 3; ++r) {
        const nn::FlatRange& span = coord.spans()[static_cast<size_t>(r)];
        TensorHeader h{
            "j", "w" + std::to_string(s), step, coord.epoch(), shard_task_id(step, s, 3), {}, ""};
        h.range = r;
        const Sent slice = sent(h, {{g.grads.data() + span.begin, span.size()}});
        for (const ChunkView& c : slice.chunks()) pool.owner.at(coord.owners()[r])->on_slice(c);
      }
    }
    for (const Sent& m : pool.to_coordinator)
      for (const ChunkView& c : m.chunks()) complete = coord.on_report(c) || complete;
    pool.to_coordinator.clear();
    ASSERT_TRUE(complete);
    ASSERT_TRUE(coord.sums_complete());
    const std::vector<std::string> failed = coord.apply("j", step, coord.norm(), pool);
    ASSERT_TRUE(failed.empty());
    // The states of steps 2 and 4 (checkpoint_every 2; 4 is the last), then nothing held.
    for (const Sent& m : pool.to_coordinator)
      for (const ChunkView& c : m.chunks()) coord.on_report(c);
    pool.to_coordinator.clear();
    if (step + 1 == 2 || step + 1 == 4) {
      ASSERT_EQ(coord.state_step(), step + 1);
      std::vector<float> p(static_cast<size_t>(P)), m(p.size()), v(p.size());
      coord.take_state(p.data(), m.data(), v.data());
      EXPECT_TRUE(same(p.data(), reference.params().data(), p.size()));
      EXPECT_TRUE(same(m.data(), reference.optimizer().m().data(), p.size()));
      EXPECT_TRUE(same(v.data(), reference.optimizer().v().data(), p.size()));
    } else {
      EXPECT_EQ(coord.state_step(), -1);
    }
    buffers = reference.buffers();  // (the coordinator's apply_elsewhere, tested elsewhere)
  }
  // After the last step every owner forgot its ranges and withdrew what it published.
  EXPECT_EQ(pool.owner.at("a")->ranges(), 0u);
  EXPECT_EQ(pool.owner.at("b")->ranges(), 0u);
  EXPECT_EQ(pool.unpublished.size(), 3u);
}

TEST(RangeOwner, CommandsThatDoNotFitNameTheJobAndRange) {
  Pool pool;
  pool.add("a");
  RangeOwners coord(3, 1000);
  const std::vector<float> x(1000, 0.5f);
  ASSERT_TRUE(coord.seed({"a"}, "j", kSpec, 0, x.data(), x.data(), x.data(), pool).empty());
  AssignMsg a;
  a.worker_id = "a";
  a.job_id = "j";
  a.kind = TaskKind::kApplyRanges;
  a.step = 0;
  a.epoch = coord.epoch();
  a.owners = coord.owners();
  a.tasks = {1};
  try {  // no slices yet
    pool.owner.at("a")->on_command(a);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("job j, range 1"), std::string::npos) << e.what();
  }
  a.epoch = coord.epoch() + 7;  // another epoch's range: not this worker's
  EXPECT_THROW(pool.owner.at("a")->on_command(a), std::runtime_error);
  // A slice of another epoch is dropped without a report.
  TensorHeader h{"j", "w", 0, coord.epoch() + 7, 0, {}, ""};
  h.range = 0;
  const Sent s = sent(h, {{x.data(), 336}});
  for (const ChunkView& c : s.chunks()) pool.owner.at("a")->on_slice(c);
  EXPECT_TRUE(pool.to_coordinator.empty());
  // A report from a worker that does not own the range is refused by the coordinator.
  TensorHeader r{"j", "x", 0, coord.epoch(), kRangeSumTask, {1.0}, ""};
  r.range = 0;
  const Sent rs = sent(r, {});
  EXPECT_THROW(coord.on_report(rs.chunks()[0]), std::runtime_error);
}

}  // namespace
}  // namespace laof::service
