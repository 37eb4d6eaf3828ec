#include "jobs/task_specs.h"

#include <charconv>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>

#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "envs/knobs.h"
#include "envs/tasks.h"
#include "flow/flow_file.h"
#include "flow/job.h"
#include "jobs/require.h"

namespace laof::jobs {
namespace fs = std::filesystem;
namespace {

// A float from a spec as the double its shortest decimal spelling denotes (sigma: 0.05f in a
// spec is the 0.05 that `laof flow extract --sigma 0.05` uses).
double exact_decimal(float f) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, f);
  return std::stod(std::string(buf, r.ptr));
}

std::string manifest_env(const std::string& dir) {
  std::error_code ec;
  const fs::path m = fs::is_directory(dir, ec) ? fs::path(dir) / data::kManifestName
                                               : fs::path(dir).parent_path() / data::kManifestName;
  if (fs::exists(m, ec)) return data::read_manifest(m.string()).env;
  return "";
}

}  // namespace

void check_flow_job(const proto::FlowJob& j) {
  require(!j.dataset_dir().empty(), "flow.dataset_dir is empty");
  require(j.sigma() >= 0.f, "flow.sigma must be > 0 (0: the task's sigma)");
  require(j.chunk() >= 0, "flow.chunk must be >= 1 (0: 16)");
  require(j.scale() >= 0 && j.scale() <= 16, "flow.scale must be in [0, 16]");
  require(j.min_area() >= 0, "flow.min_area must be >= 0");
  flow::FlowSettings s;
  if (!j.estimator().empty()) s.estimator = j.estimator();
  if (!j.mask().empty()) s.mask = j.mask();
  if (j.sigma() > 0.f) s.sigma = exact_decimal(j.sigma());
  s.scale = j.scale();
  if (j.min_area() > 0) s.min_area = j.min_area();
  try {
    s.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("flow: ") + e.what());
  }
}

flow::FlowSettings flow_settings(const proto::FlowJob& j) {
  check_flow_job(j);
  flow::FlowSettings s;
  if (!j.estimator().empty()) s.estimator = j.estimator();
  s.scale = j.scale();
  if (j.min_area() > 0) s.min_area = j.min_area();
  bool have_mask = !j.mask().empty(), have_sigma = j.sigma() > 0.f;
  if (have_mask) s.mask = j.mask();
  if (have_sigma) s.sigma = exact_decimal(j.sigma());
  const std::string env = manifest_env(j.dataset_dir());
  if (!env.empty() && (!have_mask || !have_sigma)) {
    try {
      const envs::TaskInfo& info = envs::task_info(env);
      if (!have_mask) s.mask = info.agent_prompt;
      if (!have_sigma) s.sigma = info.flow_sigma;
      have_sigma = true;
    } catch (const std::invalid_argument&) {
    }
  }
  require(have_sigma,
          "flow.sigma is required (no task known for dataset '" + j.dataset_dir() + "')");
  s.validate();
  return s;
}

int flow_chunk(const proto::FlowJob& j) {
  return j.chunk() > 0 ? j.chunk() : 16;
}

FlowPartTask flow_part_task(const proto::FlowJob& j, int64_t index) {
  const auto files = flow::dataset_files(j.dataset_dir());
  const int64_t f = index / kFlowFileStride, c = index % kFlowFileStride;
  require(index >= 0 && f < static_cast<int64_t>(files.size()),
          "flow task " + std::to_string(index) + ": no file " + std::to_string(f));
  FlowPartTask t;
  t.file = files[static_cast<size_t>(f)];
  const int n = static_cast<int>(flow::inspect_source(t.file).groups.size());
  const auto ranges = flow::chunk_ranges(n, flow_chunk(j));
  require(c < static_cast<int64_t>(ranges.size()), "flow task " + std::to_string(index) + ": " +
                                                       t.file + " has only " +
                                                       std::to_string(ranges.size()) + " chunks");
  t.begin = ranges[static_cast<size_t>(c)].first;
  t.end = ranges[static_cast<size_t>(c)].second;
  return t;
}

std::string flow_merge_file(const proto::FlowJob& j, int64_t index) {
  const auto files = flow::dataset_files(j.dataset_dir());
  require(index >= 0 && index < static_cast<int64_t>(files.size()),
          "flow merge task " + std::to_string(index) + ": no such file");
  return files[static_cast<size_t>(index)];
}

envs::GenerateOptions generate_options(const proto::DatasetJob& j) {
  envs::GenerateOptions o;
  require(!j.env().empty(), "dataset.env is empty");
  try {
    envs::task_info(j.env());
  } catch (const std::exception& e) {
    throw std::invalid_argument(std::string("dataset.env: ") + e.what());
  }
  o.env = j.env();
  require(j.episodes() >= 1 && j.episodes() <= 100000000, "dataset.episodes must be in 1..1e8");
  o.episodes = j.episodes();
  o.seed = j.seed();
  require(!j.out_dir().empty(), "dataset.out_dir is empty");
  o.out_dir = j.out_dir();
  // Knobs in name order (std::map), as the command line would set them.
  const std::map<std::string, std::string> knobs(j.knobs().begin(), j.knobs().end());
  for (const auto& [k, v] : knobs) {
    try {
      envs::set_knob(o.knobs, k, v);
    } catch (const std::exception& e) {
      throw std::invalid_argument(std::string("dataset.knobs: ") + e.what());
    }
  }
  try {
    envs::resolve_knobs(o.env, o.knobs);
  } catch (const std::exception& e) {
    throw std::invalid_argument(std::string("dataset.knobs: ") + e.what());
  }
  if (j.has_test_fraction()) o.test_fraction = j.test_fraction();
  require(o.test_fraction >= 0 && o.test_fraction < 1, "dataset.test_fraction must be in [0, 1)");
  if (j.has_epsilon()) o.epsilon = j.epsilon();
  require(o.epsilon >= 0 && o.epsilon <= 1, "dataset.epsilon must be in [0, 1]");
  if (j.has_sticky_p()) o.sticky_p = j.sticky_p();
  if (j.has_sticky_mean()) o.sticky_mean = j.sticky_mean();
  require(o.sticky_p >= 0 && o.sticky_p <= 1, "dataset.sticky_p must be in [0, 1]");
  require(o.sticky_mean >= 1 && o.sticky_mean <= 1e6, "dataset.sticky_mean must be in [1, 1e6]");
  if (j.episodes_per_file() != 0) o.episodes_per_file = j.episodes_per_file();
  require(o.episodes_per_file >= 1, "dataset.episodes_per_file must be >= 1");
  if (j.has_levels()) o.level_episodes = j.levels();
  require(o.level_episodes >= 0 && o.level_episodes <= 100000, "dataset.levels must be in 0..1e5");
  if (j.has_min_return()) o.min_return = j.min_return();
  o.ground_truth = !j.no_gt();
  o.store_render = j.store_render();
  require(!o.store_render || o.knobs.render_scale > 1,
          "dataset.store_render needs knobs render_scale > 1");
  o.overwrite = j.overwrite();
  if (j.has_gzip()) o.gzip_level = j.gzip();
  require(o.gzip_level >= 0 && o.gzip_level <= 9, "dataset.gzip must be in 0..9");
  require(j.chunk() >= 0, "dataset.chunk must be >= 1 (0: 8)");
  o.threads = 1;
  return o;
}

int dataset_chunk(const proto::DatasetJob& j) {
  return j.chunk() > 0 ? j.chunk() : 8;
}

int64_t dataset_tasks(const proto::DatasetJob& j) {
  const int64_t c = dataset_chunk(j);
  return (static_cast<int64_t>(j.episodes()) + c - 1) / c;
}

std::pair<int, int> dataset_task_episodes(const proto::DatasetJob& j, int64_t index) {
  require(index >= 0 && index < dataset_tasks(j),
          "dataset task " + std::to_string(index) + " out of range");
  const int64_t c = dataset_chunk(j);
  return {static_cast<int>(index * c),
          static_cast<int>(std::min<int64_t>(j.episodes(), (index + 1) * c))};
}

std::string dataset_part_path(const std::string& out_dir, int begin, int end) {
  return (fs::path(out_dir) / ".dataset-parts" /
          ("episodes-" + std::to_string(begin) + "-" + std::to_string(end) + ".hdf5"))
      .string();
}

std::string dataset_part_stamp(const envs::GenerateOptions& o) {
  return o.env + "|" + envs::knobs_to_json(envs::resolve_knobs(o.env, o.knobs)) + "|" +
         std::to_string(o.seed) + "|" + std::to_string(o.epsilon) + "|" +
         (o.ground_truth ? "gt" : "nogt") + "|" + (o.store_render ? "render" : "norender") +
         (o.sticky_p > 0
              ? "|sticky " + std::to_string(o.sticky_p) + " " + std::to_string(o.sticky_mean)
              : "");
}

int64_t record_dataset_part(const envs::GenerateOptions& o, int begin, int end) {
  const envs::Knobs knobs = envs::resolve_knobs(o.env, o.knobs);
  auto env = envs::make_env(o.env, knobs);
  env->set_ground_truth(o.ground_truth);
  envs::ExpertPolicy policy(o.epsilon, o.seed, envs::StickyRandom{o.sticky_p, o.sticky_mean});
  const std::string path = dataset_part_path(o.out_dir, begin, end);
  fs::create_directories(fs::path(path).parent_path());
  data::WriteOptions wo;
  wo.gzip_level = 1;  // temporary: fast
  data::TrajectoryFileWriter w(path, wo);
  int64_t frames = 0;
  for (int ep = begin; ep < end; ++ep) {
    const data::Trajectory tr =
        envs::record_episode(*env, policy, envs::episode_seed(o.seed, ep), o.store_render);
    frames += tr.T;
    w.add(tr);
  }
  w.commit({{"laof_part", dataset_part_stamp(o)},
            {"begin", std::to_string(begin)},
            {"end", std::to_string(end)}});
  return frames;
}

bool holds_dataset(const std::string& out_dir) {
  std::error_code ec;
  if (!fs::is_directory(out_dir, ec)) return false;
  for (const auto& e : fs::directory_iterator(out_dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n == data::kManifestName || ((n.rfind("train-", 0) == 0 || n.rfind("test-", 0) == 0) &&
                                     e.path().extension() == ".hdf5"))
      return true;
  }
  return false;
}

envs::GenerateSummary merge_dataset(const proto::DatasetJob& j, int threads) {
  envs::GenerateOptions o = generate_options(j);
  o.threads = std::max(1, threads);
  o.overwrite = true;  // the coordinator checked out_dir when the job started
  const std::string stamp = dataset_part_stamp(o);
  // One reader per part file, opened on first use (shared by the generator's threads).
  std::mutex mu;
  std::map<int64_t, std::shared_ptr<data::TrajectoryFileReader>> readers;  // by task
  std::map<int64_t, bool> unusable;
  o.recorded = [&](int64_t episode, data::Trajectory& out) -> bool {
    if (episode >= j.episodes()) return false;
    const int64_t task = episode / dataset_chunk(j);
    const auto [b, e] = dataset_task_episodes(j, task);
    std::shared_ptr<data::TrajectoryFileReader> r;
    {
      std::lock_guard<std::mutex> lock(mu);  // one read at a time (HDF5)
      if (unusable[task]) return false;
      auto it = readers.find(task);
      if (it == readers.end()) {
        try {
          auto rd =
              std::make_shared<data::TrajectoryFileReader>(dataset_part_path(o.out_dir, b, e));
          const data::Attributes a = rd->attributes();
          auto at = a.find("laof_part");
          if (at == a.end() || at->second != stamp ||
              rd->groups().size() != static_cast<size_t>(e - b))
            throw std::runtime_error("stale part");
          it = readers.emplace(task, rd).first;
        } catch (const std::exception&) {
          unusable[task] = true;
          return false;  // missing, stale or corrupt: played here
        }
      }
      r = it->second;
      try {
        out = r->read(r->groups()[static_cast<size_t>(episode - b)]);
        return true;
      } catch (const std::exception&) {
        return false;
      }
    }
  };
  const envs::GenerateSummary sum = envs::generate_dataset(o);
  readers.clear();
  std::error_code ec;
  fs::remove_all(fs::path(o.out_dir) / ".dataset-parts", ec);
  return sum;
}

features::ExtractOptions features_options(const proto::FeaturesJob& j) {
  require(!j.dataset_dir().empty(), "features.dataset_dir is empty");
  require(!j.onnx().empty(), "features.onnx is empty (the encoder file)");
  require(j.batch() >= 0, "features.batch must be >= 1 (0: 64)");
  features::ExtractOptions o;
  o.onnx = j.onnx();
  o.output = j.output();
  try {
    o.normalise = features::parse_normalise(j.normalise().empty() ? "laof" : j.normalise());
  } catch (const std::exception& e) {
    throw std::invalid_argument(std::string("features.normalise: ") + e.what());
  }
  o.threads = 1;
  if (j.batch() > 0) o.batch = j.batch();
  return o;
}

}  // namespace laof::jobs
