#include "nn/params.h"

#include <stdexcept>

#include "nn/rng.h"

namespace laof::nn {

int Layout::add(const std::string& name, Shape shape, Init init) {
  if (by_name_.count(name)) throw std::invalid_argument("duplicate slot name '" + name + "'");
  if (init.kind == Init::Kind::kCopyOf) {
    if (init.source < 0 || init.source >= count())
      throw std::invalid_argument("slot '" + name + "': copy_of an unregistered slot");
    if (slots_[static_cast<size_t>(init.source)].shape != shape)
      throw std::invalid_argument("slot '" + name + "': copy_of a slot of another shape");
  }
  Slot s;
  s.name = name;
  s.size = numel(shape);
  s.shape = std::move(shape);
  s.offset = total_;
  s.init = init;
  total_ += s.size;
  slots_.push_back(std::move(s));
  by_name_[name] = count() - 1;
  return count() - 1;
}

const Slot& Layout::slot(int id) const {
  if (id < 0 || id >= count()) throw std::out_of_range("slot id " + std::to_string(id));
  return slots_[static_cast<size_t>(id)];
}

int Layout::find(const std::string& name) const {
  auto it = by_name_.find(name);
  return it == by_name_.end() ? -1 : it->second;
}

namespace {
// FNV-1a of the slot's name: a slot's initial values depend on the seed and its own name only,
// never on which other slots (modules) exist or in which order they were registered.
uint64_t name_key(const std::string& name) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : name) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}
}  // namespace

void Layout::initialize(float* buf, uint64_t seed, uint64_t layout_tag) const {
  for (int id = 0; id < count(); ++id) {
    const Slot& s = slots_[static_cast<size_t>(id)];
    float* p = buf + s.offset;
    switch (s.init.kind) {
      case Init::Kind::kZeros:
        for (int64_t i = 0; i < s.size; ++i) p[i] = 0.f;
        break;
      case Init::Kind::kConstant:
        for (int64_t i = 0; i < s.size; ++i) p[i] = s.init.a;
        break;
      case Init::Kind::kUniform: {
        CounterRng rng(seed, {layout_tag, name_key(s.name)});
        for (int64_t i = 0; i < s.size; ++i) p[i] = (2.f * rng.uniform() - 1.f) * s.init.a;
        break;
      }
      case Init::Kind::kCopyOf: {
        const float* src = buf + slots_[static_cast<size_t>(s.init.source)].offset;
        for (int64_t i = 0; i < s.size; ++i) p[i] = src[i];
        break;
      }
    }
  }
}

std::vector<float> ParamStore::init_params(uint64_t seed) const {
  std::vector<float> v(static_cast<size_t>(params.total()));
  params.initialize(v.data(), seed, 1);
  return v;
}

std::vector<float> ParamStore::init_buffers(uint64_t seed) const {
  std::vector<float> v(static_cast<size_t>(buffers.total()));
  buffers.initialize(v.data(), seed, 2);
  return v;
}

void ParamStore::apply_stats(const float* stats_sum, int n_shards, float* buffer_values) const {
  if (n_shards <= 0) throw std::invalid_argument("apply_stats: n_shards must be positive");
  for (const auto& h : hooks_) h(stats_sum, n_shards, buffer_values);
}

}  // namespace laof::nn
