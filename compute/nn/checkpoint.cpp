#include "nn/checkpoint.h"

#include <google/protobuf/text_format.h>

#include <stdexcept>

#include "laof/checkpoint.pb.h"
#include "nn/safetensors.h"

namespace laof::nn {
namespace {

constexpr uint32_t kFormatVersion = 1;

std::vector<int64_t> dims(const Shape& s) {
  return std::vector<int64_t>(s.begin(), s.end());
}

void add_layout(SafetensorsFile& f, proto::CheckpointMeta& meta, const Layout& layout,
                const std::vector<float>& values, const std::string& prefix) {
  if (static_cast<int64_t>(values.size()) != layout.total())
    throw std::invalid_argument("save_checkpoint: " + prefix + " buffer holds " +
                                std::to_string(values.size()) + " floats, layout needs " +
                                std::to_string(layout.total()));
  for (const Slot& s : layout.slots()) {
    f.tensors.push_back(f32_tensor(prefix + s.name, dims(s.shape), values.data() + s.offset));
    auto* info = meta.add_tensors();
    info->set_name(prefix + s.name);
    info->set_dtype("F32");
    for (int d : s.shape) info->add_shape(d);
  }
}

void read_layout(const SafetensorsFile& f, const std::string& path, const Layout& layout,
                 std::vector<float>& values, const std::string& prefix) {
  values.assign(static_cast<size_t>(layout.total()), 0.f);
  for (const Slot& s : layout.slots()) {
    const NamedTensor* t = f.find(prefix + s.name);
    if (t == nullptr)
      throw std::runtime_error(path + ": checkpoint has no tensor '" + prefix + s.name + "'");
    try {
      copy_f32(*t, dims(s.shape), values.data() + s.offset);
    } catch (const std::exception& e) {
      throw std::runtime_error(path + ": " + e.what());
    }
  }
}

}  // namespace

void save_checkpoint(const std::string& path, const ParamStore& store, const TrainingState& st) {
  SafetensorsFile f;
  proto::CheckpointMeta meta;
  meta.set_format_version(kFormatVersion);
  meta.set_model(st.model);
  meta.set_step(st.step);
  meta.mutable_rng()->set_seed(st.rng.seed);
  meta.mutable_rng()->set_stream(st.rng.stream);
  meta.mutable_rng()->set_counter(st.rng.counter);
  add_layout(f, meta, store.params, st.params, "param/");
  add_layout(f, meta, store.buffers, st.buffers, "buffer/");
  if (st.has_optimizer) {
    const AdamWConfig& c = st.optimizer.config();
    auto* a = meta.mutable_adamw();
    a->set_beta1(c.beta1);
    a->set_beta2(c.beta2);
    a->set_eps(c.eps);
    a->set_weight_decay(c.weight_decay);
    a->set_steps(st.optimizer.steps());
    add_layout(f, meta, store.params, st.optimizer.m(), "adam_m/");
    add_layout(f, meta, store.params, st.optimizer.v(), "adam_v/");
  }
  std::string text;
  google::protobuf::TextFormat::PrintToString(meta, &text);
  f.metadata["format"] = "laof-checkpoint";
  f.metadata["laof.meta"] = text;
  write_safetensors(path, f);
}

TrainingState load_checkpoint(const std::string& path, const ParamStore& store) {
  const SafetensorsFile f = read_safetensors(path);
  auto fmt = f.metadata.find("format");
  auto meta_text = f.metadata.find("laof.meta");
  if (fmt == f.metadata.end() || fmt->second != "laof-checkpoint" || meta_text == f.metadata.end())
    throw std::runtime_error(path +
                             ": not a laof checkpoint (metadata 'format' / 'laof.meta' missing)");
  proto::CheckpointMeta meta;
  if (!google::protobuf::TextFormat::ParseFromString(meta_text->second, &meta))
    throw std::runtime_error(path + ": metadata 'laof.meta' is not a valid CheckpointMeta");
  if (meta.format_version() != kFormatVersion)
    throw std::runtime_error(path + ": checkpoint format version " +
                             std::to_string(meta.format_version()) +
                             " is not supported (expected " + std::to_string(kFormatVersion) + ")");
  TrainingState st;
  st.model = meta.model();
  st.step = meta.step();
  st.rng = RngState{meta.rng().seed(), meta.rng().stream(), meta.rng().counter()};
  read_layout(f, path, store.params, st.params, "param/");
  read_layout(f, path, store.buffers, st.buffers, "buffer/");
  size_t expected = static_cast<size_t>(store.params.count() + store.buffers.count());
  if (meta.has_adamw()) {
    const auto& a = meta.adamw();
    st.has_optimizer = true;
    st.optimizer =
        AdamW(store.params.total(), AdamWConfig{a.beta1(), a.beta2(), a.eps(), a.weight_decay()});
    st.optimizer.set_steps(a.steps());
    read_layout(f, path, store.params, st.optimizer.m(), "adam_m/");
    read_layout(f, path, store.params, st.optimizer.v(), "adam_v/");
    expected += static_cast<size_t>(2 * store.params.count());
  }
  if (f.tensors.size() != expected)
    throw std::runtime_error(path + ": checkpoint holds " + std::to_string(f.tensors.size()) +
                             " tensors, the model expects " + std::to_string(expected) +
                             " (a different model or method?)");
  return st;
}

}  // namespace laof::nn
