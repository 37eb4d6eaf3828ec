// libFuzzer's entry point for one target; LAOF_FUZZ_TARGET names the function (fuzz_targets.h).
#include "fuzz_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return laof::fuzz::LAOF_FUZZ_TARGET(data, size);
}
