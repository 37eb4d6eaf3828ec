#include "service/job_spec.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include <stdexcept>

#include "methods/synthetic.h"
#include "nn/rng.h"

namespace laof::service {
namespace {

namespace pb = google::protobuf;

class Errors : public pb::io::ErrorCollector {
 public:
  void AddError(int line, pb::io::ColumnNumber col, const std::string& msg) override {
    if (text.empty())
      text = "line " + std::to_string(line + 1) + ":" + std::to_string(col + 1) + ": " + msg;
  }
  std::string text;
};

void set_scalar(pb::Message& m, const pb::FieldDescriptor* f, const std::string& v,
                const std::string& key) {
  const pb::Reflection* r = m.GetReflection();
  auto bad = [&] { return std::invalid_argument("override '" + key + "': bad value '" + v + "'"); };
  try {
    size_t used = 0;
    switch (f->cpp_type()) {
      case pb::FieldDescriptor::CPPTYPE_INT32: {
        const int x = std::stoi(v, &used);
        if (used != v.size()) throw bad();
        f->is_repeated() ? r->AddInt32(&m, f, x) : r->SetInt32(&m, f, x);
        break;
      }
      case pb::FieldDescriptor::CPPTYPE_INT64: {
        const long long x = std::stoll(v, &used);
        if (used != v.size()) throw bad();
        f->is_repeated() ? r->AddInt64(&m, f, x) : r->SetInt64(&m, f, x);
        break;
      }
      case pb::FieldDescriptor::CPPTYPE_UINT32: {
        const unsigned long x = std::stoul(v, &used);
        if (used != v.size() || v[0] == '-') throw bad();
        f->is_repeated() ? r->AddUInt32(&m, f, static_cast<uint32_t>(x))
                         : r->SetUInt32(&m, f, static_cast<uint32_t>(x));
        break;
      }
      case pb::FieldDescriptor::CPPTYPE_UINT64: {
        const unsigned long long x = std::stoull(v, &used);
        if (used != v.size() || v[0] == '-') throw bad();
        f->is_repeated() ? r->AddUInt64(&m, f, x) : r->SetUInt64(&m, f, x);
        break;
      }
      case pb::FieldDescriptor::CPPTYPE_FLOAT: {
        const float x = std::stof(v, &used);
        if (used != v.size()) throw bad();
        f->is_repeated() ? r->AddFloat(&m, f, x) : r->SetFloat(&m, f, x);
        break;
      }
      case pb::FieldDescriptor::CPPTYPE_DOUBLE: {
        const double x = std::stod(v, &used);
        if (used != v.size()) throw bad();
        f->is_repeated() ? r->AddDouble(&m, f, x) : r->SetDouble(&m, f, x);
        break;
      }
      case pb::FieldDescriptor::CPPTYPE_BOOL: {
        if (v != "true" && v != "false") throw bad();
        f->is_repeated() ? r->AddBool(&m, f, v == "true") : r->SetBool(&m, f, v == "true");
        break;
      }
      case pb::FieldDescriptor::CPPTYPE_STRING:
        f->is_repeated() ? r->AddString(&m, f, v) : r->SetString(&m, f, v);
        break;
      default:
        throw std::invalid_argument("override '" + key + "': field is not a scalar");
    }
  } catch (const std::invalid_argument&) {
    throw;
  } catch (const std::exception&) {
    throw bad();
  }
}

void apply_one(pb::Message& root, const std::string& path, const std::string& value,
               const std::string& key) {
  pb::Message* m = &root;
  size_t start = 0;
  for (;;) {
    const size_t dot = path.find('.', start);
    const std::string name = path.substr(start, dot == std::string::npos ? dot : dot - start);
    const pb::FieldDescriptor* f = m->GetDescriptor()->FindFieldByName(name);
    if (f == nullptr)
      throw std::invalid_argument("override '" + key + "': " + m->GetDescriptor()->name() +
                                  " has no field '" + name + "'");
    if (dot == std::string::npos) {
      if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE)
        throw std::invalid_argument("override '" + key + "': '" + name + "' is a message");
      if (f->is_repeated()) {
        m->GetReflection()->ClearField(m, f);
        size_t s = 0;
        for (;;) {
          const size_t comma = value.find(',', s);
          set_scalar(*m, f, value.substr(s, comma == std::string::npos ? comma : comma - s), key);
          if (comma == std::string::npos) break;
          s = comma + 1;
        }
      } else {
        set_scalar(*m, f, value, key);
      }
      return;
    }
    if (f->cpp_type() != pb::FieldDescriptor::CPPTYPE_MESSAGE || f->is_repeated())
      throw std::invalid_argument("override '" + key + "': '" + name + "' is not a message");
    m = m->GetReflection()->MutableMessage(m, f);
    start = dot + 1;
  }
}

int or_default(int v, int d) {
  return v == 0 ? d : v;
}
float or_default(float v, float d) {
  return v == 0.f ? d : v;
}

}  // namespace

proto::JobSpec parse_spec(const std::string& text) {
  proto::JobSpec spec;
  pb::TextFormat::Parser parser;
  Errors errors;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(text, &spec))
    throw std::invalid_argument("job spec does not parse: " +
                                (errors.text.empty() ? std::string("syntax error") : errors.text));
  return spec;
}

std::string spec_text(const proto::JobSpec& spec) {
  std::string s;
  pb::TextFormat::PrintToString(spec, &s);
  return s;
}

void apply_overrides(proto::JobSpec& spec, const std::vector<std::string>& kv) {
  for (const std::string& item : kv) {
    const size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0)
      throw std::invalid_argument("override '" + item + "' is not key=value");
    const std::string key = item.substr(0, eq), value = item.substr(eq + 1);
    const std::string first = key.substr(0, key.find('.'));
    if (spec.GetDescriptor()->FindFieldByName(first) != nullptr) {
      apply_one(spec, key, value, item);
    } else if (spec.has_training()) {
      apply_one(*spec.mutable_training(), key, value, item);
    } else if (spec.has_dataset()) {
      apply_one(*spec.mutable_dataset(), key, value, item);
    } else if (spec.has_flow()) {
      apply_one(*spec.mutable_flow(), key, value, item);
    } else {
      throw std::invalid_argument("override '" + item + "': JobSpec has no field '" + first + "'");
    }
  }
}

const char* job_kind(const proto::JobSpec& spec) {
  switch (spec.kind_case()) {
    case proto::JobSpec::kTraining:
      return "training";
    case proto::JobSpec::kDataset:
      return "dataset";
    case proto::JobSpec::kFlow:
      return "flow";
    default:
      return "none";
  }
}

TrainingSetup training_setup(const proto::JobSpec& spec) {
  if (!spec.has_training())
    throw std::invalid_argument(std::string("not a training job (kind: ") + job_kind(spec) + ")");
  const proto::TrainingJob& t = spec.training();
  TrainingSetup s;
  // Model.
  const proto::ModelSpec& m = t.model();
  const std::string method = m.method().empty() ? "laof" : m.method();
  if (method == "lapo")
    s.model.method = methods::Method::kLapo;
  else if (method == "laof")
    s.model.method = methods::Method::kLaof;
  else
    throw std::invalid_argument("model.method '" + method +
                                "' is not supported by the service (supported: lapo, laof)");
  if (!m.latent().empty() && m.latent() != "vq")
    throw std::invalid_argument("model.latent '" + m.latent() +
                                "' is not supported by the service (supported: vq)");
  s.model.image_size = or_default(m.image_size(), 64);
  if (s.model.image_size < 8 || s.model.image_size > 256 || s.model.image_size % 8 != 0)
    throw std::invalid_argument("model.image_size must be a multiple of 8 in [8, 256], got " +
                                std::to_string(s.model.image_size));
  if (m.impala_channels_size() > 0) {
    if (m.impala_channels_size() != 3)
      throw std::invalid_argument("model.impala_channels needs 3 values, got " +
                                  std::to_string(m.impala_channels_size()));
    s.model.impala_channels.assign(m.impala_channels().begin(), m.impala_channels().end());
    for (int c : s.model.impala_channels)
      if (c < 1 || c > 1024)
        throw std::invalid_argument("model.impala_channels must be in [1, 1024]");
  }
  s.model.impala_features = or_default(m.impala_features(), 256);
  s.model.unet_base = or_default(m.unet_base(), 24);
  if (s.model.impala_features < 1 || s.model.impala_features > 4096 || s.model.unet_base < 1 ||
      s.model.unet_base > 512)
    throw std::invalid_argument("model.impala_features / unet_base out of range");
  s.model.flow_weight = or_default(m.flow_weight(), 1.f);
  s.image_size = s.model.image_size;
  // Optimisation.
  const proto::OptimSpec& o = t.optim();
  if (t.steps() <= 0 || t.steps() > 100000000)
    throw std::invalid_argument("steps must be in [1, 1e8], got " + std::to_string(t.steps()));
  s.steps = t.steps();
  s.train.batch_size = or_default(t.batch_size(), 32);
  s.train.micro_shards = or_default(t.micro_shards(), 4);
  if (s.train.micro_shards < 1 || s.train.micro_shards > 1024)
    throw std::invalid_argument("micro_shards must be in [1, 1024], got " +
                                std::to_string(s.train.micro_shards));
  if (s.train.batch_size < 1 || s.train.batch_size > 65536 ||
      s.train.batch_size % s.train.micro_shards != 0)
    throw std::invalid_argument("batch_size " + std::to_string(s.train.batch_size) +
                                " must be a positive multiple of micro_shards " +
                                std::to_string(s.train.micro_shards));
  s.train.seed = t.seed() == 0 ? 1 : t.seed();
  s.train.clip_norm = or_default(o.clip_norm(), 2.f);
  s.train.adamw.weight_decay = or_default(o.weight_decay(), 0.01f);
  s.train.schedule.base_lr = or_default(o.lr(), 3e-4f);
  s.train.schedule.warmup_steps = o.warmup_steps() == 0 ? 50 : o.warmup_steps();
  s.train.schedule.start_factor = or_default(o.warmup_start_factor(), 0.1f);
  s.train.schedule.end_factor = or_default(o.end_factor(), 0.01f);
  s.train.schedule.total_steps = s.steps;
  if (s.train.schedule.warmup_steps < 0 || !(s.train.schedule.base_lr > 0.f))
    throw std::invalid_argument("optim.lr must be positive and warmup_steps >= 0");
  if (t.checkpoint_every() < 0) throw std::invalid_argument("checkpoint_every must be >= 0");
  s.checkpoint_every = t.checkpoint_every();
  if (t.sync_every() > 1)
    throw std::invalid_argument(
        "sync_every > 1 (local SGD) is not implemented by the service; use 0 or 1");
  // Data.
  switch (t.data().source_case()) {
    case proto::DataSource::kSynthetic:
      if (t.data().synthetic() != "rolling_noise")
        throw std::invalid_argument("data.synthetic '" + t.data().synthetic() +
                                    "' is unknown (known: rolling_noise)");
      s.data = "synthetic:rolling_noise";
      break;
    case proto::DataSource::kDatasetDir:
      throw std::invalid_argument(
          "data.dataset_dir is not supported by the service yet (needs compute/data)");
    default:
      throw std::invalid_argument("data: set synthetic or dataset_dir");
  }
  s.data_seed = nn::hash_u64(s.train.seed, 0x64617461u);  // "data"
  return s;
}

methods::BatchSource rolling_noise(int s, uint64_t seed) {
  return methods::rolling_noise(s, seed);
}

TrainingRun::TrainingRun(const TrainingSetup& s, int threads)
    : setup(s),
      model(s.model),
      trainer(
          model,
          [&] {
            methods::TrainConfig c = s.train;
            c.threads = threads;
            return c;
          }(),
          rolling_noise(s.image_size, s.data_seed)) {}

}  // namespace laof::service
