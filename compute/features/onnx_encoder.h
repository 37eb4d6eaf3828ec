#pragma once
// A frozen image encoder from an ONNX file, run through OpenCV's dnn module (issue 18: the
// paper's LIBERO half encodes frames and flow images with a frozen DINOv2; a user brings its
// export, the tests use features/patch_encoder.h).
//
// The file's graph is read with the ONNX schema first, so that a wrong file is an error naming
// it and the tensor before OpenCV sees it:
//   - its first input that is not an initializer is the image, [N, 3, S, S] (N symbolic or 1
//     or more; S fixed); frames of another size are an error naming both sizes;
//   - the output is the one named (default: the graph's first output); a missing name is an
//     error listing the outputs.
// encode(): frames [n, S, S, 3] uint8 (RGB, as datasets store them) -> features [n, P, D],
// normalised first as
//   laof       x / 255 - 0.5                        (the project's pixels)
//   imagenet   (x / 255 - mean_c) / std_c, mean (0.485, 0.456, 0.406), std (0.229, 0.224, 0.225)
// Outputs of rank 3 [n, P, D] are tokens as they are (a ViT's, its class token included);
// rank 4 [n, D, h, w] (a CNN's map) become P = h w tokens in row-major order; rank 2 [n, D]
// is one token. One object per thread (OpenCV nets are not shared); deterministic for a given
// OpenCV thread count.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace laof::features {

enum class Normalise { kLaof, kImagenet };
Normalise parse_normalise(const std::string& name);  // "laof" | "imagenet"
const char* normalise_name(Normalise n);

struct EncoderGraphInfo {
  std::string input;                 // the image input's name
  std::vector<int64_t> input_shape;  // -1 for a symbolic dimension
  std::vector<std::string> outputs;
};
// Reads the graph's interface; throws std::runtime_error naming the file.
EncoderGraphInfo read_encoder_info(const std::string& path);

class OnnxEncoder {
 public:
  // Throws std::runtime_error naming the file: unreadable, not ONNX, an input that is not
  // [N,3,S,S], an unknown output, or a model OpenCV cannot run.
  OnnxEncoder(const std::string& path, const std::string& output = "",
              Normalise normalise = Normalise::kLaof);
  ~OnnxEncoder();
  OnnxEncoder(const OnnxEncoder&) = delete;
  OnnxEncoder& operator=(const OnnxEncoder&) = delete;

  int image_size() const;
  int tokens() const;  // P, from a forward pass at construction
  int dim() const;     // D
  const std::string& output() const;
  const std::string& path() const;
  const std::string& sha256() const;  // of the file's bytes
  // `where` names the frames in errors (e.g. "data/x/train-00000.hdf5 demo3 obs").
  std::vector<float> encode(const uint8_t* frames, int n, int height, int width,
                            const std::string& where) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace laof::features
