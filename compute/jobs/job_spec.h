#pragma once
// Job specs (proto/laof/job.proto): protobuf text parsing with positions in errors, key=value
// overrides, and the translation of a TrainingJob into the compute library's configurations
// with the paper's defaults. Used by `laof train` (one process) and by the service (the
// coordinator and the workers build the same TrainingRun from the same spec text). Everything
// invalid throws std::invalid_argument with the field and the reason.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "laof/job.pb.h"
#include "methods/probe.h"
#include "methods/trainer.h"

namespace laof::jobs {

// `where` prefixes the position: "<where>:line:col: reason" ("job spec" by default).
proto::JobSpec parse_spec(const std::string& text, const std::string& where = "job spec");
std::string spec_text(const proto::JobSpec& spec);
// Applies "path=value" overrides, path in field names relative to the job's kind ("steps",
// "model.image_size"; for an evaluation job "checkpoint", "training.steps") or, when the kind
// has no such field, relative to JobSpec ("name", "training.steps" of a training job). Repeated
// scalars take comma-separated values ("impala_channels=4,8,8"). When an override sets the
// model's method (model.method; an evaluation job's training.model.method) and none sets
// "name", the spec's name (if any) gets "-<method>" appended: one spec per task serves every
// method, and "fish16" run with model.method=lapo is named "fish16-lapo".
void apply_overrides(proto::JobSpec& spec, const std::vector<std::string>& kv);

// training | dataset | flow | evaluation | none
const char* job_kind(const proto::JobSpec& spec);
// Makes every directory and file path of the spec absolute (lexically normal), as a spec is
// submitted: the coordinator and the workers resolve paths in the same shared filesystem, not
// relative to their own working directories. Empty paths stay empty.
void make_paths_absolute(proto::JobSpec& spec);
// The training spec inside an evaluation job (name kept), checked like a training job's, with
// out_dir required, and the checkpoint too except for bc (behaviour cloning has no stage 1,
// so its evaluation job has no checkpoint); throws std::invalid_argument.
proto::JobSpec evaluation_training_spec(const proto::JobSpec& evaluation);
// Where an evaluation job's stage-2 policy lives (out_dir/policy.safetensors): the service
// distils it across workers and writes it there before the final evaluation task reads it.
std::string evaluation_policy_file(const proto::JobSpec& evaluation);

struct DataSetup {
  bool synthetic = false;   // "rolling_noise" (no dataset, stage 1 only)
  std::string dataset_dir;  // otherwise
  std::string flow_field;   // "obs_sam" | "obs_of"; "" when the method has no flow loss
  std::string train_split = "train", test_split = "test";
  double test_fraction = 0;  // > 0: split a dataset without a test split in memory
  uint64_t split_seed = 0;
};

struct ProbeSetup {
  int64_t every = 0;        // stage-1 steps between probes; 0: only at step 0 and the end
  int samples = 0;          // scored test windows at most; 0: every test window
  int fit_windows = 16384;  // fit windows at most
  methods::ProbeConfig cfg;
};

struct DistillSetup {       // stage 2
  int64_t steps = 0;        // 0: stages 2 and 3 are skipped
  nn::LrSchedule schedule;  // warm-up from 0 to lr, then linear to 0 (the paper's)
  int batch_size = 32;
};

struct DecoderSetup {  // stage 3
  int64_t steps = 500;
  float lr = 1e-3f;
  int batch_size = 128;
  int episodes = 100;  // standard error ~ std / 10 (issue 15 item 4)
  uint64_t rollout_seed = 1000000;
  int max_episode_steps = 0;
  bool fit_idm = true;      // decoder.input "idm" or "both"
  bool fit_policy = false;  // decoder.input "policy" or "both"
};

struct TrainingSetup {
  methods::ModelConfig model;
  methods::TrainConfig train;
  int64_t steps = 0;  // stage 1
  int64_t checkpoint_every = 0;
  DataSetup data;
  uint64_t data_seed = 0;  // windows of (step, shard) and the labelled subset come from it
  int image_size = 0;
  int num_actions = 0;         // model.num_actions as the spec gives it (0: from the dataset)
  double action_ratio = 0.01;  // labelled share of the training windows (0: none)
  ProbeSetup probe;
  DistillSetup distill;
  DecoderSetup decoder;
};
// Checks the TrainingJob and fills the defaults; throws std::invalid_argument naming the
// field. Does not open the dataset (the service's coordinator checks specs without it).
TrainingSetup training_setup(const proto::JobSpec& spec);

class BatchData;  // dataset_batches.h

// A model, its data and its trainer built from a setup; opens the dataset when there is one
// (throws std::runtime_error naming the directory or file when it is unusable).
struct TrainingRun {
  explicit TrainingRun(const TrainingSetup& s, int threads = 1);
  ~TrainingRun();
  // Replaces the trainer's parameters and buffers by a checkpoint's (a stage-1 checkpoint, or
  // a training job's ckpt-N / final file); throws, naming the file, if its tensors do not match
  // this model. Returns the checkpoint's step; the trainer's step counter is left alone.
  int64_t load_parameters(const std::string& checkpoint);
  std::shared_ptr<BatchData> data;  // null for synthetic data
  TrainingSetup setup;              // with the dataset's action space filled in
  methods::LatentActionModel model;
  methods::Trainer trainer;
};

}  // namespace laof::jobs
