#pragma once
// A frozen image encoder the project makes itself, written in the ONNX format (issue 18: the
// tests and the demo need an encoder without downloading DINOv2). A fixed random projection of
// each p x p patch, as a ViT's patch embedding at initialisation:
//
//   input  "image"           [N, 3, S, S] float: pixels as laof feeds its nets (uint8/255 - 0.5)
//   Conv(W [D,3,p,p], B [D], kernel p, stride p, no padding)           -> [N, D, S/p, S/p]
//   Reshape to [N, D, P] (P = (S/p)^2), Transpose (0, 2, 1)
//   output "patch_features"  [N, P, D]: token i is patch (i / (S/p), i % (S/p))
//
// W and B are drawn U(-1/sqrt(3 p p), 1/sqrt(3 p p)) from CounterRng(seed): the same file for
// the same spec. The batch dimension is symbolic ("N").
#include <cstdint>
#include <string>
#include <vector>

namespace laof::features {

struct PatchEncoderSpec {
  int image_size = 32;
  int patch = 8;
  int dim = 32;
  uint64_t seed = 1;
  int tokens() const { return (image_size / patch) * (image_size / patch); }
};

struct PatchEncoderWeights {
  std::vector<float> w;  // [D, 3, p, p]
  std::vector<float> b;  // [D]
};

// Throws std::invalid_argument for a patch that does not divide the image, or sizes < 1.
PatchEncoderWeights patch_encoder_weights(const PatchEncoderSpec& s);
// Writes the model (atomically); returns its weights.
PatchEncoderWeights write_patch_encoder_onnx(const std::string& path, const PatchEncoderSpec& s);
// The encoder computed directly, in double: frames [n, S, S, 3] uint8 -> [n, P, D] (the
// known answer the ONNX run is compared with).
std::vector<float> patch_encoder_reference(const PatchEncoderSpec& s, const PatchEncoderWeights& w,
                                           const uint8_t* frames, int n);

}  // namespace laof::features
