#include "jobs/job_spec.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include <cmath>
#include <filesystem>
#include <optional>
#include <stdexcept>

#include "jobs/dataset_batches.h"
#include "jobs/require.h"
#include "methods/synthetic.h"
#include "nn/checkpoint.h"
#include "nn/rng.h"

namespace laof::jobs {
namespace {

namespace pb = google::protobuf;

class Errors : public pb::io::ErrorCollector {
 public:
  void AddError(int line, pb::io::ColumnNumber col, const std::string& msg) override {
    if (text.empty()) text = std::to_string(line + 1) + ":" + std::to_string(col + 1) + ": " + msg;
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

// Sets the field at `path` below root; returns its descriptor.
const pb::FieldDescriptor* apply_one(pb::Message& root, const std::string& path,
                                     const std::string& value, const std::string& key) {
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
      return f;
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

proto::JobSpec parse_spec(const std::string& text, const std::string& where) {
  proto::JobSpec spec;
  pb::TextFormat::Parser parser;
  Errors errors;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(text, &spec))
    throw std::invalid_argument(where + ":" +
                                (errors.text.empty() ? std::string(" syntax error") : errors.text));
  return spec;
}

std::string spec_text(const proto::JobSpec& spec) {
  std::string s;
  pb::TextFormat::PrintToString(spec, &s);
  return s;
}

void apply_overrides(proto::JobSpec& spec, const std::vector<std::string>& kv) {
  bool name_set = false;
  std::optional<std::string> method;  // the last model.method override
  for (const std::string& item : kv) {
    const size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0)
      throw std::invalid_argument("override '" + item + "' is not key=value");
    const std::string key = item.substr(0, eq), value = item.substr(eq + 1);
    const std::string first = key.substr(0, key.find('.'));
    // The job's kind first (an evaluation job's "training.steps" means its own training
    // spec, not JobSpec.training), then JobSpec's own fields ("name", "training.seed").
    pb::Message* kind = spec.has_training()  ? static_cast<pb::Message*>(spec.mutable_training())
                        : spec.has_dataset() ? static_cast<pb::Message*>(spec.mutable_dataset())
                        : spec.has_flow()    ? static_cast<pb::Message*>(spec.mutable_flow())
                        : spec.has_evaluation()
                            ? static_cast<pb::Message*>(spec.mutable_evaluation())
                        : spec.has_ppo()      ? static_cast<pb::Message*>(spec.mutable_ppo())
                        : spec.has_features() ? static_cast<pb::Message*>(spec.mutable_features())
                                              : nullptr;
    const pb::FieldDescriptor* f = nullptr;
    if (kind != nullptr && kind->GetDescriptor()->FindFieldByName(first) != nullptr)
      f = apply_one(*kind, key, value, item);
    else if (spec.GetDescriptor()->FindFieldByName(first) != nullptr)
      f = apply_one(spec, key, value, item);
    else
      throw std::invalid_argument("override '" + item + "': JobSpec has no field '" + first + "'");
    if (f == proto::JobSpec::descriptor()->FindFieldByName("name")) name_set = true;
    if (f == proto::ModelSpec::descriptor()->FindFieldByName("method")) method = value;
  }
  // One spec serves every method (deploy/jobs/<task><size>.textproto): the run it makes for an
  // overridden method is named after both, so that runs of different methods do not share a
  // name (nor `laof train`'s default directory runs/<name>).
  if (method && !name_set && !spec.name().empty()) spec.set_name(spec.name() + "-" + *method);
}

const char* job_kind(const proto::JobSpec& spec) {
  switch (spec.kind_case()) {
    case proto::JobSpec::kTraining:
      return "training";
    case proto::JobSpec::kDataset:
      return "dataset";
    case proto::JobSpec::kFlow:
      return "flow";
    case proto::JobSpec::kEvaluation:
      return "evaluation";
    case proto::JobSpec::kPpo:
      return "ppo";
    case proto::JobSpec::kFeatures:
      return "features";
    default:
      return "none";
  }
}

namespace {

// Every float / double field set anywhere in `m` must be finite (NaN passes most range checks).
void require_finite(const pb::Message& m, const std::string& prefix) {
  const pb::Reflection* r = m.GetReflection();
  std::vector<const pb::FieldDescriptor*> fields;
  r->ListFields(m, &fields);
  for (const pb::FieldDescriptor* f : fields) {
    const std::string name = prefix + f->name();
    const int n = f->is_repeated() ? r->FieldSize(m, f) : 1;
    for (int i = 0; i < n; ++i) {
      double v = 0;
      if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_FLOAT)
        v = f->is_repeated() ? r->GetRepeatedFloat(m, f, i) : r->GetFloat(m, f);
      else if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_DOUBLE)
        v = f->is_repeated() ? r->GetRepeatedDouble(m, f, i) : r->GetDouble(m, f);
      else if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE)
        require_finite(f->is_repeated() ? r->GetRepeatedMessage(m, f, i) : r->GetMessage(m, f),
                       name + ".");
      require(std::isfinite(v), name + " must be a finite number");
    }
  }
}
}  // namespace

TrainingSetup training_setup(const proto::JobSpec& spec) {
  if (!spec.has_training())
    throw std::invalid_argument(std::string("not a training job (kind: ") + job_kind(spec) + ")");
  const proto::TrainingJob& t = spec.training();
  require_finite(t, "");
  TrainingSetup s;
  // Model.
  const proto::ModelSpec& m = t.model();
  s.model.method = methods::parse_method(m.method().empty() ? "laof" : m.method());
  const methods::MethodTraits traits = methods::traits(s.model.method);
  if (m.latent().empty() || m.latent() == "vq")
    s.model.latent = methods::Latent::kVq;
  else if (m.latent() == "gaussian")
    s.model.latent = methods::Latent::kGaussian;
  else
    throw std::invalid_argument("model.latent '" + m.latent() + "' is unknown (vq, gaussian)");
  s.model.image_size = or_default(m.image_size(), 64);
  require(s.model.image_size >= 8 && s.model.image_size <= 256 && s.model.image_size % 8 == 0,
          "model.image_size must be a multiple of 8 in [8, 256], got " +
              std::to_string(s.model.image_size));
  require(m.num_actions() >= 0 && m.num_actions() <= 1000000,
          "model.num_actions must be in [0, 1e6] (0: from the dataset), got " +
              std::to_string(m.num_actions()));
  s.num_actions = m.num_actions();
  if (s.num_actions > 0) s.model.num_actions = s.num_actions;
  if (m.impala_channels_size() > 0) {
    require(m.impala_channels_size() == 3, "model.impala_channels needs 3 values, got " +
                                               std::to_string(m.impala_channels_size()));
    s.model.impala_channels.assign(m.impala_channels().begin(), m.impala_channels().end());
    for (int c : s.model.impala_channels)
      require(c >= 1 && c <= 1024, "model.impala_channels must be in [1, 1024]");
  }
  s.model.impala_features = or_default(m.impala_features(), 256);
  s.model.unet_base = or_default(m.unet_base(), 24);
  require(s.model.impala_features >= 1 && s.model.impala_features <= 4096,
          "model.impala_features must be in [1, 4096]");
  require(s.model.unet_base >= 1 && s.model.unet_base <= 512,
          "model.unet_base must be in [1, 512]");
  s.model.flow_weight = or_default(m.flow_weight(), 1.f);
  s.model.kl_weight = or_default(m.kl_weight(), 1e-6f);
  s.model.flow_pool = m.flow_pool();
  require(s.model.flow_pool >= 0 && s.model.flow_pool <= 64, "model.flow_pool must be in [0, 64]");
  require(s.model.flow_weight >= 0.f && s.model.kl_weight >= 0.f,
          "model.flow_weight and model.kl_weight must be >= 0");
  s.model.vq.decay = or_default(m.vq_decay(), 0.999f);
  require(s.model.vq.decay >= 0.f && s.model.vq.decay < 1.f, "model.vq_decay must be in [0, 1)");
  s.model.vq.num_codes = or_default(m.vq_codes(), 64);
  s.model.vq.restart = m.has_vq_restart() ? m.vq_restart() : 0.1f;
  require(s.model.vq.restart >= 0.f && s.model.vq.restart < 1.f,
          "model.vq_restart must be in [0, 1)");
  require(s.model.vq.num_codes >= 2 && s.model.vq.num_codes <= 4096,
          "model.vq_codes must be in [2, 4096]");
  if (m.backbone().empty() || m.backbone() == "impala") {
    s.model.backbone = methods::Backbone::kImpala;
    require(!m.has_transformer(),
            "model.transformer is set, but model.backbone is '" +
                (m.backbone().empty() ? std::string("impala") : m.backbone()) +
                "' (set backbone: \"st_transformer\")");
  } else if (m.backbone() == "st_transformer") {
    s.model.backbone = methods::Backbone::kStTransformer;
    const proto::TransformerSpec& tr = m.transformer();
    methods::TransformerShape& ts = s.model.transformer;
    ts.patch = or_default(tr.patch(), 8);
    ts.dim = or_default(tr.dim(), 64);
    ts.heads = or_default(tr.heads(), 4);
    ts.depth = or_default(tr.depth(), 2);
    ts.mlp_hidden = or_default(tr.mlp_hidden(), 2 * ts.dim);
    require(ts.patch >= 1 && s.model.image_size % ts.patch == 0,
            "model.transformer.patch " + std::to_string(ts.patch) +
                " must be >= 1 and divide model.image_size " + std::to_string(s.model.image_size));
    require(ts.dim >= 1 && ts.dim <= 4096, "model.transformer.dim must be in [1, 4096]");
    require(ts.heads >= 1 && ts.dim % ts.heads == 0,
            "model.transformer.heads " + std::to_string(ts.heads) +
                " must be >= 1 and divide model.transformer.dim " + std::to_string(ts.dim));
    require(ts.depth >= 1 && ts.depth <= 64, "model.transformer.depth must be in [1, 64]");
    require(ts.mlp_hidden >= 1 && ts.mlp_hidden <= 16384,
            "model.transformer.mlp_hidden must be in [1, 16384]");
    require(!traits.flow_input, std::string(methods::method_name(s.model.method)) +
                                    ": its IDM reads one flow image; the st_transformer IDM "
                                    "reads two frames (use model.backbone impala)");
  } else {
    throw std::invalid_argument("model.backbone '" + m.backbone() +
                                "' is unknown (impala, st_transformer)");
  }
  if (m.language().empty() || m.language() == "none") {
    require(m.text_dim() == 0,
            "model.text_dim is set, but model.language is none (set "
            "language: \"bag_of_words\")");
  } else if (m.language() == "bag_of_words") {
    s.model.text_dim = or_default(m.text_dim(), 32);
    require(s.model.text_dim >= 1 && s.model.text_dim <= 4096,
            "model.text_dim must be in [1, 4096]");
    require(t.data().synthetic().empty(),
            "model.language bag_of_words needs a dataset with instructions, not synthetic data");
  } else {
    throw std::invalid_argument("model.language '" + m.language() +
                                "' is unknown (none, bag_of_words)");
  }
  s.image_size = s.model.image_size;
  // Labels.
  // The supervised ceiling trains on the true actions of every training window by default.
  // So does behaviour cloning (its upper bound); action_ratio 0.01 gives BC on the subset.
  const bool bc = traits.behaviour_cloning;
  s.action_ratio = t.has_action_ratio() ? t.action_ratio() : traits.supervised || bc ? 1.0 : 0.01;
  require(s.action_ratio >= 0.0 && s.action_ratio <= 1.0,
          "action_ratio must be in [0, 1], got " + std::to_string(s.action_ratio));
  if (traits.action_decoder || bc)
    require(s.action_ratio > 0.0, std::string(methods::method_name(s.model.method)) +
                                      " trains on labelled batches: action_ratio must be > 0");
  s.model.action_ratio = traits.action_decoder ? static_cast<float>(s.action_ratio) : 0.f;
  // Optimisation.
  const proto::OptimSpec& o = t.optim();
  require(t.steps() >= (bc ? 0 : 1) && t.steps() <= 100000000,
          "steps must be in [1, 1e8], got " + std::to_string(t.steps()));
  s.steps = bc ? 0 : t.steps();  // bc has no stage 1 (the resolved spec says steps: 0)
  s.train.batch_size = or_default(t.batch_size(), 32);
  s.train.micro_shards = or_default(t.micro_shards(), 4);
  require(s.train.micro_shards >= 1 && s.train.micro_shards <= 1024,
          "micro_shards must be in [1, 1024], got " + std::to_string(s.train.micro_shards));
  require(s.train.batch_size >= 1 && s.train.batch_size <= 65536 &&
              s.train.batch_size % s.train.micro_shards == 0,
          "batch_size " + std::to_string(s.train.batch_size) +
              " must be a positive multiple of micro_shards " +
              std::to_string(s.train.micro_shards));
  s.train.threads = or_default(t.threads(), 2);
  require(s.train.threads >= 1 && s.train.threads <= 256, "threads must be in [1, 256]");
  s.train.seed = t.seed() == 0 ? 1 : t.seed();
  s.train.clip_norm = or_default(o.clip_norm(), 2.f);
  s.train.adamw.weight_decay = or_default(o.weight_decay(), 0.01f);
  s.train.schedule.base_lr = or_default(o.lr(), 3e-4f);
  s.train.schedule.warmup_steps = o.warmup_steps() == 0 ? 50 : o.warmup_steps();
  s.train.schedule.start_factor = or_default(o.warmup_start_factor(), 0.1f);
  s.train.schedule.end_factor = or_default(o.end_factor(), 0.01f);
  s.train.schedule.total_steps = s.steps;
  require(s.train.schedule.warmup_steps >= 0 && s.train.schedule.base_lr > 0.f,
          "optim.lr must be positive and optim.warmup_steps >= 0");
  require(t.checkpoint_every() >= 0, "checkpoint_every must be >= 0");
  s.checkpoint_every = t.checkpoint_every();
  require(t.sync_every() >= 0 && t.sync_every() <= 100000, "sync_every must be in [0, 1e5]");
  s.train.sync_every = std::max(1, t.sync_every());
  require(t.reduce_ranges() >= 0 && t.reduce_ranges() <= 1024,
          "reduce_ranges must be in [0, 1024], got " + std::to_string(t.reduce_ranges()));
  s.train.reduce_ranges = std::max(1, t.reduce_ranges());
  require(s.train.reduce_ranges == 1 || s.train.sync_every == 1,
          "reduce_ranges " + std::to_string(s.train.reduce_ranges) +
              " needs sync_every 0 or 1 (local SGD averages whole replicas)");
  // Data.
  const bool flow_loss = traits.flow_decoder || traits.fdm_predicts_flow || traits.flow_input;
  switch (t.data().source_case()) {
    case proto::DataSource::kSynthetic:
      require(t.data().synthetic() == "rolling_noise",
              "data.synthetic '" + t.data().synthetic() + "' is unknown (known: rolling_noise)");
      require(!traits.action_decoder || traits.supervised,
              "data.synthetic has no labelled split; use a dataset_dir for " +
                  std::string(methods::method_name(s.model.method)));
      s.data.synthetic = true;
      break;
    case proto::DataSource::kDatasetDir:
      require(!t.data().dataset_dir().empty(), "data.dataset_dir is empty");
      s.data.dataset_dir = t.data().dataset_dir();
      break;
    default:
      throw std::invalid_argument("data: set synthetic or dataset_dir");
  }
  const std::string field = t.data().flow_field().empty() ? "obs_sam" : t.data().flow_field();
  require(field == "obs_sam" || field == "obs_of",
          "data.flow_field '" + field + "' is unknown (obs_sam, obs_of)");
  s.data.flow_field = flow_loss ? field : "";
  if (!t.data().train_split().empty()) s.data.train_split = t.data().train_split();
  if (!t.data().test_split().empty()) s.data.test_split = t.data().test_split();
  s.data.test_fraction = t.data().test_fraction();
  require(s.data.test_fraction >= 0 && s.data.test_fraction < 1,
          "data.test_fraction must be in [0, 1) (0: no split), got " +
              std::to_string(s.data.test_fraction));
  require(
      s.data.test_fraction == 0 || (s.data.train_split == "train" && s.data.test_split == "test"),
      "data.test_fraction splits into 'train' and 'test': leave data.train_split and "
      "data.test_split unset");
  s.data.split_seed = t.data().split_seed();
  s.data_seed = nn::hash_u64(s.train.seed, 0x64617461u);  // "data"
  // Probe.
  const proto::ProbeSpec& p = t.probe();
  require(p.every() >= 0, "probe.every must be >= 0");
  s.probe.every = p.every();
  if (s.train.sync_every > 1)  // local SGD: parameters exist only at round ends
    require(s.probe.every % s.train.sync_every == 0 && s.checkpoint_every % s.train.sync_every == 0,
            "with sync_every " + std::to_string(s.train.sync_every) +
                " (local SGD), probe.every and checkpoint_every must be multiples of it");
  s.probe.cfg.min_steps = or_default(p.steps(), 1500);
  s.probe.cfg.epochs = or_default(p.epochs(), 3);
  s.probe.samples = p.samples();
  s.probe.fit_windows = or_default(p.fit_windows(), 16384);
  s.probe.cfg.seed = nn::hash_u64(s.train.seed, 0x70726f6265u);  // "probe"
  require(s.probe.cfg.min_steps >= 1 && s.probe.cfg.min_steps <= 1000000,
          "probe.steps must be in [1, 1e6]");
  require(s.probe.cfg.epochs >= 0 && s.probe.cfg.epochs <= 1000,
          "probe.epochs must be in [0, 1000]");
  require(s.probe.samples == 0 || (s.probe.samples >= 4 && s.probe.samples <= 1000000),
          "probe.samples must be 0 (every test window) or in [4, 1e6]");
  require(s.probe.fit_windows >= 4 && s.probe.fit_windows <= 1000000,
          "probe.fit_windows must be in [4, 1e6]");
  // Stage 2.
  const proto::DistillSpec& d = t.distill();
  require(d.steps() >= 0 && d.steps() <= 100000000, "distill.steps must be in [0, 1e8]");
  s.distill.steps = d.steps();
  s.distill.batch_size = or_default(d.batch_size(), s.train.batch_size);
  require(s.distill.batch_size % s.train.micro_shards == 0 && s.distill.batch_size > 0,
          "distill.batch_size must be a positive multiple of micro_shards");
  s.distill.schedule.base_lr = or_default(d.lr(), 2e-4f);
  s.distill.schedule.warmup_steps = d.warmup_steps() > 0 ? d.warmup_steps() : s.distill.steps / 10;
  s.distill.schedule.total_steps = s.distill.steps;
  s.distill.schedule.start_factor = 0.f;
  s.distill.schedule.end_factor = 0.f;
  require(s.distill.schedule.base_lr > 0.f, "distill.lr must be positive");
  if (s.distill.steps > 0)
    require(!s.data.synthetic, "stages 2 and 3 need a dataset_dir (distill.steps > 0)");
  if (bc)
    require(s.distill.steps > 0,
            "bc trains its policy in stage 2 on true actions: distill.steps must be > 0");
  // Stage 3.
  const proto::DecoderSpec& dec = t.decoder();
  s.decoder.steps = dec.steps() == 0 ? 500 : dec.steps();
  s.decoder.lr = or_default(dec.lr(), 1e-3f);
  s.decoder.batch_size = or_default(dec.batch_size(), 128);
  s.decoder.episodes = or_default(dec.episodes(), 100);
  s.decoder.rollout_seed = dec.rollout_seed() == 0 ? 1000000 : dec.rollout_seed();
  s.decoder.max_episode_steps = dec.max_episode_steps();
  const std::string input = dec.input().empty() ? "idm" : dec.input();
  require(input == "idm" || input == "policy" || input == "both",
          "decoder.input: '" + input + "' is not one of idm, policy, both");
  s.decoder.fit_idm = input != "policy";
  s.decoder.fit_policy = input != "idm";
  require(s.decoder.steps > 0 && s.decoder.lr > 0.f && s.decoder.batch_size > 0 &&
              s.decoder.episodes > 0 && s.decoder.episodes <= 100000 &&
              s.decoder.max_episode_steps >= 0,
          "decoder: steps, lr, batch_size, episodes must be positive, max_episode_steps >= 0");
  return s;
}

void make_paths_absolute(proto::JobSpec& spec) {
  auto absolute = [](std::string* p) {
    if (!p->empty()) *p = std::filesystem::absolute(*p).lexically_normal().string();
  };
  if (spec.has_dataset()) absolute(spec.mutable_dataset()->mutable_out_dir());
  if (spec.has_flow()) absolute(spec.mutable_flow()->mutable_dataset_dir());
  if (spec.has_evaluation()) {
    absolute(spec.mutable_evaluation()->mutable_checkpoint());
    absolute(spec.mutable_evaluation()->mutable_out_dir());
    absolute(spec.mutable_evaluation()->mutable_training()->mutable_data()->mutable_dataset_dir());
  }
  if (spec.has_training() && spec.training().data().has_dataset_dir())
    absolute(spec.mutable_training()->mutable_data()->mutable_dataset_dir());
  if (spec.has_training()) absolute(spec.mutable_training()->mutable_out_dir());
  if (spec.has_ppo()) {
    proto::PpoJob& p = *spec.mutable_ppo();
    if (p.training().data().has_dataset_dir())
      absolute(p.mutable_training()->mutable_data()->mutable_dataset_dir());
    absolute(p.mutable_training()->mutable_out_dir());
    absolute(p.mutable_policy_checkpoint());
  }
  if (spec.has_features()) {
    absolute(spec.mutable_features()->mutable_dataset_dir());
    absolute(spec.mutable_features()->mutable_onnx());
  }
}

proto::JobSpec evaluation_training_spec(const proto::JobSpec& e) {
  if (!e.has_evaluation())
    throw std::invalid_argument(std::string("not an evaluation job (kind: ") + job_kind(e) + ")");
  require(!e.evaluation().out_dir().empty(), "evaluation.out_dir is empty");
  proto::JobSpec t;
  t.set_name(e.name());
  *t.mutable_training() = e.evaluation().training();
  const TrainingSetup s = training_setup(t);
  const bool bc = methods::traits(s.model.method).behaviour_cloning;
  require(!e.evaluation().checkpoint().empty() || bc, "evaluation.checkpoint is empty");
  require(e.evaluation().checkpoint().empty() || !bc,
          "evaluation.checkpoint: bc has no stage 1, leave it out");
  require(!s.data.synthetic, "evaluation jobs need a dataset_dir (stages 2 and 3)");
  return t;
}

std::string evaluation_policy_file(const proto::JobSpec& e) {
  return e.evaluation().out_dir() + "/policy.safetensors";
}

TrainingRun::TrainingRun(const TrainingSetup& s, int threads)
    : data(s.data.synthetic ? nullptr : std::make_shared<BatchData>(s)),
      setup(data ? data->resolved(s) : s),
      model(setup.model),
      trainer(
          model,
          [&] {
            methods::TrainConfig c = setup.train;
            c.threads = threads;
            return c;
          }(),
          data ? data->source() : methods::rolling_noise(s.image_size, s.data_seed)) {}

TrainingRun::~TrainingRun() = default;

int64_t TrainingRun::load_parameters(const std::string& checkpoint) {
  nn::TrainingState st = nn::load_checkpoint(checkpoint, model.store());
  trainer.params() = std::move(st.params);
  trainer.buffers() = std::move(st.buffers);
  return st.step;
}

}  // namespace laof::jobs
