// Checkpoint files: the safetensors container from memory, then load_checkpoint of the same
// bytes against a small parameter store (two params, one buffer), as a resumed job reads it.
#include "nn/checkpoint.h"

#include <google/protobuf/stubs/logging.h>
#include <unistd.h>

#include <fstream>
#include <stdexcept>

#include "fuzz_targets.h"
#include "nn/safetensors.h"

namespace laof::fuzz {

nn::ParamStore& fuzz_store() {
  static nn::ParamStore* store = [] {
    google::protobuf::SetLogHandler(nullptr);  // rejected metadata is expected, not news
    auto* s = new nn::ParamStore();
    s->add_param("w", {2, 3}, nn::Init::uniform(1.f));
    s->add_param("b", {3}, nn::Init::zeros());
    s->add_buffer("running_mean", {3}, nn::Init::zeros());
    return s;
  }();
  return *store;
}

std::string scratch_path(const char* what) {
  return "/tmp/laof-fuzz-" + std::to_string(getpid()) + "-" + what;
}

int checkpoint(const uint8_t* data, size_t size) {
  try {
    const nn::SafetensorsFile f = nn::decode_safetensors({data, size}, "fuzz");
    // Whatever decodes re-encodes and decodes to the same tensors.
    const std::vector<uint8_t> again = nn::encode_safetensors(f, "fuzz");
    const nn::SafetensorsFile g = nn::decode_safetensors(again, "fuzz");
    if (g.tensors.size() != f.tensors.size() || g.metadata != f.metadata)
      throw std::logic_error("safetensors does not round-trip");
    for (size_t i = 0; i < f.tensors.size(); ++i)
      if (g.tensors[i].bytes != f.tensors[i].bytes || g.tensors[i].shape != f.tensors[i].shape)
        throw std::logic_error("safetensors tensor does not round-trip");
  } catch (const std::runtime_error&) {
    return 0;  // rejected: no file worth loading
  } catch (const std::invalid_argument&) {
    return 0;
  }
  const std::string path = scratch_path("ckpt.safetensors");
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    const nn::TrainingState st = nn::load_checkpoint(path, fuzz_store());
    if (st.params.size() != static_cast<size_t>(fuzz_store().params.total()) ||
        st.buffers.size() != static_cast<size_t>(fuzz_store().buffers.total()))
      throw std::logic_error("load_checkpoint returned the wrong sizes");
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  std::remove(path.c_str());
  return 0;
}

}  // namespace laof::fuzz
