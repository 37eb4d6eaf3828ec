// `laof features make-encoder` and `laof features extract` (issue 18): frozen ONNX image
// encoders for the paper's LIBERO half (compute/features).
//   laof features make-encoder --out F.onnx [--image-size S] [--patch P] [--dim D] [--seed K]
//       writes the project's own encoder: a fixed random projection of each patch
//       (features/patch_encoder.h), for tests and the demo (no download)
//   laof features extract DIR --onnx F.onnx [--output NAME] [--normalise laof|imagenet]
//       [--threads N] [--batch B]
//       every frame and flow image of DIR through the encoder, stored in DIR/features/
//       (features/extract.h); a rerun does only what is missing or changed
#include <cstdio>
#include <memory>
#include <string>

#include "features/extract.h"
#include "features/patch_encoder.h"
#include "options.h"

namespace laof::cli {

namespace {
struct FeaturesOptions {
  std::string out, dir, onnx, output, normalise = "laof";
  features::PatchEncoderSpec spec;
  int threads = 2, batch = 64;
};
}  // namespace

void add_features(CLI::App& laof, Command& run) {
  auto o = std::make_shared<FeaturesOptions>();
  CLI::App& f = *laof.add_subcommand("features", "frozen ONNX image encoders");
  f.require_subcommand(1);
  CLI::App& make = *f.add_subcommand("make-encoder", "write laof's own small ONNX patch encoder");
  make.add_option("--out", o->out, "the .onnx file to write")->required();
  make.add_option("--image-size,--image_size", o->spec.image_size, "frame size S")
      ->capture_default_str();
  make.add_option("--patch", o->spec.patch, "patch side p (divides S)")->capture_default_str();
  make.add_option("--dim", o->spec.dim, "feature width D")->capture_default_str();
  make.add_option("--seed", o->spec.seed, "seed of the projection")->capture_default_str();
  make.callback([o, &run] {
    run = [o] {
      features::write_patch_encoder_onnx(o->out, o->spec);
      std::printf("wrote %s: [N,3,%d,%d] -> patch_features [N,%d,%d] (patch %d, seed %llu)\n",
                  o->out.c_str(), o->spec.image_size, o->spec.image_size, o->spec.tokens(),
                  o->spec.dim, o->spec.patch, static_cast<unsigned long long>(o->spec.seed));
      return 0;
    };
  });
  CLI::App& ex = *f.add_subcommand("extract", "encode every frame and flow image of a dataset");
  ex.add_option("DIR", o->dir, "the dataset")->required();
  ex.add_option("--onnx", o->onnx, "the encoder")->required();
  ex.add_option("--output", o->output, "the encoder's output to store (default: its first)");
  ex.add_option("--normalise", o->normalise, "laof (x/255 - 0.5) or imagenet")
      ->capture_default_str();
  ex.add_option("--threads", o->threads, "files encoded side by side (same result)")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  ex.add_option("--batch", o->batch, "frames per encoder call")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  ex.callback([o, &run] {
    run = [o] {
      features::ExtractOptions e;
      e.onnx = o->onnx;
      e.output = o->output;
      e.normalise = features::parse_normalise(o->normalise);
      e.threads = o->threads;
      e.batch = o->batch;
      const features::ExtractResult r = features::extract_features(o->dir, e);
      std::printf(
          "%s: %d files, %d written, %d already done; %lld images encoded to [%d tokens x %d] in "
          "%.1f s (%.0f images/s)\n",
          o->dir.c_str(), r.files, r.written, r.already_done, static_cast<long long>(r.frames),
          r.tokens, r.dim, r.seconds,
          r.seconds > 0 ? static_cast<double>(r.frames) / r.seconds : 0.0);
      return 0;
    };
  });
}

}  // namespace laof::cli
