#pragma once
// `laof features extract DIR --onnx ENCODER.onnx` (issue 18): every frame (obs) and flow image
// (obs_sam, where the dataset has it) of a dataset through a frozen ONNX encoder
// (features/onnx_encoder.h), stored next to the data:
//
//   DIR/features/<file>.safetensors   for each dataset file DIR/<file>.hdf5, with tensors
//       "<group>/obs"      [T, P, D] F32   the features of the group's frames
//       "<group>/obs_sam"  [T, P, D] F32   of its flow images (when the group has them)
//   and metadata: encoder_sha256, encoder_output, normalise, tokens, dim, source (the file's
//   name) and source_stamp ("<bytes>:<mtime ns>" of the dataset file when it was read).
//
// Idempotent: a features file whose metadata matches (same encoder bytes, output,
// normalisation and source stamp) is left alone, so a rerun after a kill does only the
// files not yet written, and a changed dataset file or encoder is done again. Each file is
// written atomically (a reader sees none or all of it). Files run side by side on `threads`
// threads (nn::parallel_for), each file on one of `threads` encoders, OpenCV itself
// single-threaded (as in laof_flow): the features do not depend on the thread count. Dataset
// files are opened and read under one process-wide lock, so concurrent calls (a worker's tasks
// side by side) are safe whether or not the HDF5 build is thread-safe. A file
// that fails does not stop the others; the first error is rethrown at the end. Frames go through
// the encoder in batches of `batch` frames of one group, in order.
#include <cstdint>
#include <string>
#include <vector>

#include "features/onnx_encoder.h"

namespace laof::features {

struct ExtractOptions {
  std::string onnx;
  std::string output;  // "" = the graph's first output
  Normalise normalise = Normalise::kLaof;
  int threads = 1;
  int batch = 64;
  int only_file = -1;  // >= 0: only dataset file `only_file` of extract_files() (a service task)
};

// The dataset's files in the order extract_features takes them (the manifest's, each once).
std::vector<std::string> extract_files(const std::string& dataset_dir);

struct ExtractResult {
  int files = 0;         // dataset files
  int written = 0;       // features files written now
  int already_done = 0;  // left alone (matching metadata)
  int64_t frames = 0;    // frames and flow images encoded now
  double seconds = 0;    // wall time
  int tokens = 0, dim = 0;
};

std::string features_path(const std::string& dataset_dir, const std::string& file);
// Throws std::runtime_error naming the dataset, the file, the group or the encoder.
ExtractResult extract_features(const std::string& dataset_dir, const ExtractOptions& o);

}  // namespace laof::features
