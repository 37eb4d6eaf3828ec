#pragma once
// Checkpoints: one safetensors file holding every tensor of a training run, written atomically.
//   param/<slot>    parameters          (F32, slot shape)
//   buffer/<slot>   persistent buffers  (BN running stats, VQ codebooks)
//   adam_m/<slot>, adam_v/<slot>        AdamW moments (when an optimizer is saved)
// plus metadata "format" = "laof-checkpoint", "laof.meta" = laof.proto.CheckpointMeta in
// protobuf text format (step, RNG state, AdamW config and step count, tensor list).
// Loading checks every slot of the ParamStore against the file (names, shapes, dtype) and
// throws std::runtime_error naming the file and the tensor on any mismatch; values are restored
// bit for bit.
#include <cstdint>
#include <string>
#include <vector>

#include "nn/optim/adamw.h"
#include "nn/params.h"
#include "nn/rng.h"

namespace laof::nn {

struct TrainingState {
  std::string model;
  std::vector<float> params;
  std::vector<float> buffers;
  bool has_optimizer = false;
  AdamW optimizer;
  int64_t step = 0;
  RngState rng;
};

void save_checkpoint(const std::string& path, const ParamStore& store, const TrainingState& st);
TrainingState load_checkpoint(const std::string& path, const ParamStore& store);

}  // namespace laof::nn
