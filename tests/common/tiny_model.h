#pragma once
// The tiny latent-action model the trainer and service tests share: 16 px, IMPALA (4, 8, 8)
// with 32 features, U-Net base 4 (a few thousand parameters; a step takes milliseconds).
#include "methods/latent_action_model.h"

namespace laof::testutil {

inline methods::ModelConfig tiny_model(methods::Method m = methods::Method::kLaof) {
  methods::ModelConfig c;
  c.method = m;
  c.image_size = 16;
  c.impala_channels = {4, 8, 8};
  c.impala_features = 32;
  c.unet_base = 4;
  return c;
}

}  // namespace laof::testutil
