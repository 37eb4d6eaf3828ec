#pragma once
// Job specs (proto/laof/job.proto) as the service reads them: protobuf text parsing with line
// numbers in errors, key=value overrides, and the translation of a TrainingJob into the compute
// library's ModelConfig / TrainConfig / BatchSource. Everything invalid throws
// std::invalid_argument with the reason (the coordinator rejects the job with it).
#include <memory>
#include <string>
#include <vector>

#include "laof/job.pb.h"
#include "methods/trainer.h"

namespace laof::service {

proto::JobSpec parse_spec(const std::string& text);
std::string spec_text(const proto::JobSpec& spec);
// Applies "path=value" overrides, path in field names relative to JobSpec ("training.steps")
// or, when the first name is not a JobSpec field, relative to the job's kind ("steps",
// "model.image_size"). Repeated scalars take comma-separated values ("impala_channels=4,8,8").
void apply_overrides(proto::JobSpec& spec, const std::vector<std::string>& kv);

const char* job_kind(const proto::JobSpec& spec);  // training | dataset | flow | none

struct TrainingSetup {
  methods::ModelConfig model;
  methods::TrainConfig train;
  int64_t steps = 0;
  int64_t checkpoint_every = 0;
  std::string data;  // "synthetic:rolling_noise"
  uint64_t data_seed = 0;
  int image_size = 0;
};
// Checks the TrainingJob and fills the paper's defaults; throws std::invalid_argument.
TrainingSetup training_setup(const proto::JobSpec& spec);

// The synthetic task of `laof demo`: o_t is noise, o_t+1 is o_t rolled one pixel by a hidden
// action in {up, down, left, right}, the flow target is the action's colour. Data of
// (step, shard) come from CounterRng(seed, {step, shard}).
methods::BatchSource rolling_noise(int image_size, uint64_t seed);

// A model and its trainer built from a setup (the trainer refers to the model).
struct TrainingRun {
  explicit TrainingRun(const TrainingSetup& s, int threads = 1);
  TrainingSetup setup;
  methods::LatentActionModel model;
  methods::Trainer trainer;
};

}  // namespace laof::service
