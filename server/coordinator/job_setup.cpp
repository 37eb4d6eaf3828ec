#include "coordinator/job_setup.h"

#include <google/protobuf/text_format.h>

#include <filesystem>
#include <stdexcept>
#include <utility>
#include <vector>

#include "coordinator/evaluation_driver.h"
#include "coordinator/pipeline_driver.h"
#include "coordinator/ppo_driver.h"
#include "coordinator/task_drivers.h"
#include "coordinator/training_driver.h"
#include "features/onnx_encoder.h"
#include "jobs/job_spec.h"
#include "jobs/ppo.h"
#include "jobs/task_specs.h"
#include "methods/latent_action_model.h"

namespace laof::service {
namespace {

std::string no_trailing_slash(std::string s) {
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return s;
}

// The directories a job reads or writes, as its spec names them (field, path, writes); a
// training job without out_dir writes only into the coordinator's state directory.
struct JobDir {
  const char* field;
  std::string path;
  bool writes;
};
std::vector<JobDir> job_dirs(const proto::JobSpec& spec) {
  if (spec.has_dataset()) return {{"dataset.out_dir", spec.dataset().out_dir(), true}};
  if (spec.has_flow()) return {{"flow.dataset_dir", spec.flow().dataset_dir(), true}};
  if (spec.has_training()) {
    std::vector<JobDir> v;
    if (!spec.training().data().dataset_dir().empty())
      v.push_back({"training.data.dataset_dir", spec.training().data().dataset_dir(), false});
    if (!spec.training().out_dir().empty())
      v.push_back({"training.out_dir", spec.training().out_dir(), true});
    return v;
  }
  if (spec.has_features()) return {{"features.dataset_dir", spec.features().dataset_dir(), true}};
  if (spec.has_ppo()) {
    std::vector<JobDir> v = {
        {"ppo.training.data.dataset_dir", spec.ppo().training().data().dataset_dir(), false}};
    if (!spec.ppo().training().out_dir().empty())
      v.push_back({"ppo.training.out_dir", spec.ppo().training().out_dir(), true});
    return v;
  }
  if (spec.has_evaluation())
    return {{"evaluation.training.data.dataset_dir",
             spec.evaluation().training().data().dataset_dir(), false},
            {"evaluation.out_dir", spec.evaluation().out_dir(), true}};
  return {};
}

// A job's directories as (normalised absolute path, writes), for the overlap check.
std::vector<std::pair<std::string, bool>> job_paths(const proto::JobSpec& spec) {
  std::vector<std::pair<std::string, bool>> v;
  for (const JobDir& d : job_dirs(spec)) {
    std::error_code ec;
    const std::filesystem::path a = std::filesystem::absolute(d.path, ec);
    v.emplace_back(no_trailing_slash((ec ? std::filesystem::path(d.path) : a).lexically_normal()),
                   d.writes);
  }
  return v;
}

bool within(const std::string& a, const std::string& b) {  // a == b or a below b
  return a == b || (a.size() > b.size() && a.compare(0, b.size(), b) == 0 && a[b.size()] == '/');
}

}  // namespace

void check_out_roots(const proto::JobSpec& spec, const std::vector<std::string>& roots) {
  if (roots.empty()) return;
  namespace fs = std::filesystem;
  std::string listed;
  for (const auto& r : roots) listed += (listed.empty() ? "'" : ", '") + r + "'";
  for (const JobDir& d : job_dirs(spec)) {
    if (!d.writes) continue;
    const std::string field = d.field;
    const std::string& dir = d.path;
    const auto refuse = [&](const std::string& why) {
      throw std::invalid_argument(field + " '" + dir + "' " + why + " (--out-root allows only " +
                                  listed + ")");
    };
    if (dir.empty() || !fs::path(dir).is_absolute()) refuse("is not an absolute path");
    const std::string lexical = no_trailing_slash(fs::path(dir).lexically_normal().string());
    std::error_code ec;
    const std::string resolved = no_trailing_slash(fs::weakly_canonical(lexical, ec).string());
    if (ec) refuse("cannot be resolved: " + ec.message());
    bool in_lexical = false, in_resolved = false;
    for (const auto& r : roots) {
      const std::string root = no_trailing_slash(fs::path(r).lexically_normal().string());
      std::error_code rec;
      const std::string real_root = no_trailing_slash(fs::weakly_canonical(root, rec).string());
      in_lexical = in_lexical || within(lexical, root);
      in_resolved = in_resolved || (!rec && within(resolved, real_root));
    }
    if (!in_lexical) refuse("is not under an allowed output root");
    if (!in_resolved)
      refuse("resolves through a symlink to '" + resolved + "', which is not under an allowed " +
             "output root");
  }
}

std::string sanitize_name(const std::string& name) {
  std::string out;
  for (char c : name)
    if (((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '-') &&
        out.size() < 40)
      out += c;
  return out.empty() ? "job" : out;
}

JobKind job_kind(const proto::JobSpec& spec) {
  switch (spec.kind_case()) {
    case proto::JobSpec::kTraining:
      return JobKind::kTraining;
    case proto::JobSpec::kDataset:
      return JobKind::kDataset;
    case proto::JobSpec::kFlow:
      return JobKind::kFlow;
    case proto::JobSpec::kEvaluation:
      return JobKind::kEvaluation;
    case proto::JobSpec::kPpo:
      return JobKind::kPpo;
    case proto::JobSpec::kFeatures:
      return JobKind::kFeatures;
    default:
      return JobKind::kNone;
  }
}

std::unique_ptr<JobDriver> make_driver(const proto::JobSpec& spec, const std::string& text,
                                       const std::string& id, const std::string& dir,
                                       const JournalState& j, Journal& journal) {
  if (spec.has_training()) {
    if (methods::traits(jobs::training_setup(spec).model.method).behaviour_cloning) {
      // Behaviour cloning has no stage 1: its stage 2 (on true actions) and stage 3 run as an
      // evaluation job without a checkpoint, into training.out_dir.
      proto::JobSpec e;
      e.set_name(spec.name());
      *e.mutable_evaluation()->mutable_training() = spec.training();
      e.mutable_evaluation()->set_out_dir(spec.training().out_dir());
      std::string etext;
      google::protobuf::TextFormat::PrintToString(e, &etext);
      return std::make_unique<EvaluationDriver>(e, etext, id, dir, j, journal);
    }
    if (spec.training().distill().steps() > 0)
      return std::make_unique<PipelineDriver>(spec, text, id, dir, j, journal);
    return std::make_unique<TrainingDriver>(spec, text, id, dir, j, journal);
  }
  if (spec.has_flow()) return make_flow_driver(spec, text, id, j);
  if (spec.has_dataset()) return make_dataset_driver(spec, text, id, j);
  if (spec.has_evaluation())
    return std::make_unique<EvaluationDriver>(spec, text, id, dir, j, journal);
  if (spec.has_ppo()) return std::make_unique<PpoDriver>(spec, text, id, dir, j, journal);
  if (spec.has_features()) return make_features_driver(spec, text, id, j);
  throw std::invalid_argument(
      "job spec has no kind (training, dataset, flow, evaluation, ppo or features)");
}

bool conflict(const proto::JobSpec& x, const proto::JobSpec& y) {
  for (const auto& [p, w] : job_paths(x))
    for (const auto& [q, v] : job_paths(y))
      if ((w || v) && (within(p, q) || within(q, p))) return true;
  return false;
}

void check_spec(const proto::JobSpec& spec) {
  if (spec.has_flow()) return jobs::check_flow_job(spec.flow());
  if (spec.has_dataset()) {
    jobs::generate_options(spec.dataset());
    return;
  }
  if (spec.has_features()) {
    const features::ExtractOptions o = jobs::features_options(spec.features());
    try {  // the encoder's interface, as every worker will read it
      features::OnnxEncoder check(o.onnx, o.output, o.normalise);
    } catch (const std::exception& e) {
      throw std::invalid_argument(std::string("features.onnx: ") + e.what());
    }
    return;
  }
  if (spec.has_ppo()) {
    (void)jobs::ppo_config(spec);  // every field, and the policy's training spec
    const std::string& out = spec.ppo().training().out_dir();
    if (!out.empty() && !std::filesystem::path(out).is_absolute())
      throw std::invalid_argument("ppo.training.out_dir must be an absolute path, got '" + out +
                                  "'");
    return;
  }
  if (spec.has_evaluation()) {
    const jobs::TrainingSetup s = jobs::training_setup(jobs::evaluation_training_spec(spec));
    methods::LatentActionModel probe(s.model);
    return;
  }
  if (!spec.has_training())
    throw std::invalid_argument(
        "job spec has no kind (training, dataset, flow, evaluation, ppo or features)");
  const jobs::TrainingSetup s = jobs::training_setup(spec);
  methods::LatentActionModel probe(s.model);  // shape errors surface here
  if (s.distill.steps > 0) {
    // Stages 2-3 run on the workers from stage 1's checkpoint: both must be where every host
    // sees them, never in the coordinator's private --state.
    const std::string& out = spec.training().out_dir();
    if (out.empty())
      throw std::invalid_argument(
          "training.out_dir is required when distill.steps > 0: the workers read stage 1's "
          "checkpoint there and write stages 2-3 into out_dir/eval (a path every host sees)");
    if (!std::filesystem::path(out).is_absolute())
      throw std::invalid_argument("training.out_dir must be an absolute path, got '" + out + "'");
  }
}

}  // namespace laof::service
