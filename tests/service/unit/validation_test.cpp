#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "jobs/job_spec.h"
#include "transport/wire.h"

namespace laof::service {
namespace {

ChunkView chunk(uint32_t index, uint32_t n_chunks, uint64_t offset, uint64_t total, uint64_t n) {
  static std::vector<float> buf(kChunkFloats);
  ChunkView c;
  c.job_id = "j";
  c.chunk = index;
  c.n_chunks = n_chunks;
  c.offset = offset;
  c.total_floats = total;
  c.data = buf.data();
  c.n = n;
  return c;
}

TEST(Validation, TensorChunksAreCheckedAgainstTheExpectedSize) {
  const uint64_t total = kChunkFloats * 2 + 10;  // 3 chunks
  EXPECT_EQ(validate(chunk(0, 3, 0, total, kChunkFloats), total), "");
  EXPECT_EQ(validate(chunk(2, 3, 2 * kChunkFloats, total, 10), total), "");
  struct Bad {
    ChunkView c;
    const char* why;
  } bad[] = {
      {chunk(0, 3, 0, total + 1, kChunkFloats), "total differs"},
      {chunk(0, 4, 0, total, kChunkFloats), "chunk count differs"},
      {chunk(3, 3, 3 * kChunkFloats, total, 0), "index out of range"},
      {chunk(1, 3, 0, total, kChunkFloats), "offset wrong"},
      {chunk(2, 3, 2 * kChunkFloats, total, 11), "length wrong"},
      {chunk(0, 3, 0, uint64_t{1} << 40, kChunkFloats), "huge total"},
  };
  for (const Bad& b : bad) EXPECT_NE(validate(b.c, total), "") << b.why;
  ChunkView many = chunk(0, 3, 0, total, kChunkFloats);
  many.metrics.assign(kMaxMetrics + 1, 0.0);
  EXPECT_NE(validate(many, total), "");
}

TEST(Validation, AssemblyTakesEachChunkOnce) {
  const uint64_t total = kChunkFloats + 3;
  TensorAssembly a(total);
  EXPECT_TRUE(a.add(chunk(1, 2, kChunkFloats, total, 3)));
  EXPECT_FALSE(a.add(chunk(1, 2, kChunkFloats, total, 3)));
  EXPECT_FALSE(a.complete());
  EXPECT_TRUE(a.add(chunk(0, 2, 0, total, kChunkFloats)));
  EXPECT_TRUE(a.complete());
}

TEST(Validation, IdsAndMessages) {
  EXPECT_EQ(check_id("tiny-1", "job"), "");
  EXPECT_NE(check_id("", "job"), "");
  EXPECT_NE(check_id("a b", "job"), "");
  EXPECT_NE(check_id(std::string(200, 'a'), "job"), "");
  EXPECT_NE(validate(SubmitMsg{"", "c", "x"}), "");
  EXPECT_NE(validate(SubmitMsg{"r", "c", std::string(kMaxSpecLength + 1, 'x')}), "");
  WorkerStatusMsg w;
  w.worker_id = "w1";
  w.threads = 0;
  EXPECT_NE(validate(w), "");
  w.threads = 4;
  EXPECT_EQ(validate(w), "");
  AssignMsg a;
  a.job_id = "j";
  EXPECT_NE(validate(a), "");  // no tasks
  a.tasks = {1, -2};
  EXPECT_NE(validate(a), "");
  a.tasks = {1, 2};
  EXPECT_EQ(validate(a), "");
  a.param_floats = kMaxTensorFloats;
  a.buffer_floats = 1;
  EXPECT_NE(validate(a), "");
}

TEST(JobSpec, DefaultsOverridesAndRejections) {
  proto::JobSpec spec = jobs::parse_spec(R"(name: "t" training { data { synthetic: "rolling_noise" }
                                      steps: 10 })");
  jobs::TrainingSetup s = jobs::training_setup(spec);
  EXPECT_EQ(s.train.batch_size, 32);
  EXPECT_EQ(s.train.micro_shards, 4);
  EXPECT_EQ(s.model.image_size, 64);
  EXPECT_EQ(s.model.impala_channels, (std::vector<int>{64, 128, 128}));
  EXPECT_FLOAT_EQ(s.train.schedule.base_lr, 3e-4f);
  jobs::apply_overrides(
      spec, {"steps=20", "model.impala_channels=4,8,8", "training.seed=9", "name=other"});
  s = jobs::training_setup(spec);
  EXPECT_EQ(s.steps, 20);
  EXPECT_EQ(s.model.impala_channels, (std::vector<int>{4, 8, 8}));
  EXPECT_EQ(s.train.seed, 9u);
  EXPECT_EQ(spec.name(), "other");
  EXPECT_THROW(jobs::apply_overrides(spec, {"nosuch=1"}), std::invalid_argument);
  EXPECT_THROW(jobs::apply_overrides(spec, {"steps=abc"}), std::invalid_argument);
  EXPECT_THROW(jobs::apply_overrides(spec, {"steps"}), std::invalid_argument);
  EXPECT_THROW(jobs::parse_spec("training { steps: }"), std::invalid_argument);
  auto rejects = [](const std::string& text, const std::string& needle) {
    try {
      jobs::training_setup(jobs::parse_spec(text));
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << "accepted: " << text;
  };
  const std::string data = "data { synthetic: \"rolling_noise\" } ";
  rejects("training { " + data + "steps: 5 model { method: \"nosuch\" } }", "nosuch");
  rejects("training { " + data + "steps: 0 }", "steps");
  rejects("training { " + data + "steps: 5 batch_size: 10 micro_shards: 4 }", "multiple");
  rejects("training { steps: 5 }", "data");
  rejects("training { data { synthetic: \"other\" } steps: 5 }", "other");
  rejects("training { " + data + "steps: 8 sync_every: 4 probe { every: 6 } }", "sync_every");
  rejects("training { " + data + "steps: 8 sync_every: -1 }", "sync_every");
  rejects("dataset { env: \"x\" }", "not a training job");
}

TEST(Validation, AWorkersThroughputIsReadAsZeroWhenNegativeOrNotFinite) {
  laof_wire_WorkerStatus s{};
  s.worker_id = const_cast<char*>("w1");
  s.threads = 2;
  s.shards_per_s = std::nan("");
  s.mean_shard_ms = -1.0;
  s.bytes_in_per_s = std::numeric_limits<double>::infinity();
  s.bytes_out_per_s = 12.5;
  s.bytes_in = 100;
  const WorkerStatusMsg m = from_wire(s);
  EXPECT_EQ(validate(m), "");  // only shown, so the worker still counts
  EXPECT_EQ(m.shards_per_s, 0.0);
  EXPECT_EQ(m.mean_shard_ms, 0.0);
  EXPECT_EQ(m.bytes_in_per_s, 0.0);
  EXPECT_EQ(m.bytes_out_per_s, 12.5);
  EXPECT_EQ(m.bytes_in, 100u);
}

}  // namespace
}  // namespace laof::service
