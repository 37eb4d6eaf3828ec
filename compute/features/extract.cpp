#include "features/extract.h"

#include <sys/stat.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <set>
#include <stdexcept>
#include <vector>

#include "data/dataset.h"
#include "data/trajectory_file.h"
#include "io/files.h"
#include "nn/parallel.h"
#include "nn/safetensors.h"

namespace laof::features {
namespace {
namespace fs = std::filesystem;

std::string stamp_of(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw std::runtime_error(path + ": cannot stat");
  return std::to_string(st.st_size) + ":" +
         std::to_string(static_cast<int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec);
}

struct FileJob {
  std::string rel;                  // relative to the dataset directory
  std::vector<std::string> groups;  // every group of the file, in manifest order
};

std::map<std::string, std::string> wanted_metadata(const OnnxEncoder& e, const ExtractOptions& o,
                                                   const std::string& rel,
                                                   const std::string& stamp) {
  return {{"encoder_sha256", e.sha256()},
          {"encoder_output", e.output()},
          {"normalise", normalise_name(o.normalise)},
          {"tokens", std::to_string(e.tokens())},
          {"dim", std::to_string(e.dim())},
          {"source", rel},
          {"source_stamp", stamp}};
}

// True when `path` holds features made from this source with this encoder (its header only is
// read, not the features).
bool up_to_date(const std::string& path, const std::map<std::string, std::string>& want) {
  if (!fs::exists(path)) return false;
  try {
    const std::map<std::string, std::string> have = nn::read_safetensors_metadata(path);
    for (const auto& [k, v] : want) {
      const auto it = have.find(k);
      if (it == have.end() || it->second != v) return false;
    }
    return true;
  } catch (const std::exception&) {
    return false;  // unreadable: written again
  }
}
// Every open, read and close of a dataset file in this process takes turns. Debian's
// libhdf5 (serial) is built with H5_HAVE_THREADSAFE and serialises its calls itself; the lock
// keeps this code correct with a build that is not.
std::mutex& hdf5_mutex() {
  static std::mutex mu;
  return mu;
}

}  // namespace

std::vector<std::string> extract_files(const std::string& dataset_dir) {
  const data::Dataset ds = data::Dataset::open(dataset_dir);
  std::vector<std::string> files;
  for (const data::ManifestFile& f : ds.manifest().files)
    if (std::find(files.begin(), files.end(), f.path) == files.end()) files.push_back(f.path);
  return files;
}

std::string features_path(const std::string& dataset_dir, const std::string& file) {
  fs::path p(file);
  return (fs::path(dataset_dir) / "features" / p.parent_path() / p.stem()).string() +
         ".safetensors";
}

ExtractResult extract_features(const std::string& dataset_dir, const ExtractOptions& o) {
  if (o.threads < 1 || o.batch < 1)
    throw std::invalid_argument("features extract: threads and batch must be >= 1");
  const auto t0 = std::chrono::steady_clock::now();
  cv::setNumThreads(0);  // OpenCV single-threaded: files run side by side (see the header)
  const data::Dataset ds = data::Dataset::open(dataset_dir);
  // One job per dataset file; a file split into train and test entries is one job.
  std::vector<FileJob> jobs;
  std::map<std::string, size_t> index;
  for (const data::ManifestFile& f : ds.manifest().files) {
    auto [it, fresh] = index.emplace(f.path, jobs.size());
    if (fresh) jobs.push_back({f.path, {}});
    for (const data::TrajectoryRef& t : f.trajectories) jobs[it->second].groups.push_back(t.group);
  }
  if (jobs.empty()) throw std::runtime_error(dataset_dir + ": the dataset has no files");
  if (o.only_file >= 0) {
    if (o.only_file >= static_cast<int>(jobs.size()))
      throw std::invalid_argument(dataset_dir + ": file " + std::to_string(o.only_file) + " of " +
                                  std::to_string(jobs.size()));
    jobs = {jobs[static_cast<size_t>(o.only_file)]};
  }
  // The encoder is checked here, before any file is read; it is the first of the pool.
  const int n_threads = std::min<int>(o.threads, static_cast<int>(jobs.size()));
  std::vector<std::unique_ptr<OnnxEncoder>> encoders;
  encoders.push_back(std::make_unique<OnnxEncoder>(o.onnx, o.output, o.normalise));
  for (int i = 1; i < n_threads; ++i)
    encoders.push_back(std::make_unique<OnnxEncoder>(o.onnx, o.output, o.normalise));
  ExtractResult r;
  r.files = static_cast<int>(jobs.size());
  r.tokens = encoders.front()->tokens();
  r.dim = encoders.front()->dim();
  std::atomic<int> written{0}, done{0};
  std::atomic<int64_t> frames{0};
  // OpenCV nets are not shared between threads: a file takes a free encoder for its duration.
  std::mutex pool_mu;
  std::mutex& hdf5_mu = hdf5_mutex();
  std::vector<OnnxEncoder*> free_encoders;
  for (auto& e : encoders) free_encoders.push_back(e.get());
  nn::parallel_for(static_cast<int>(jobs.size()), n_threads, [&](int j) {
    OnnxEncoder* taken;
    {
      std::lock_guard<std::mutex> lock(pool_mu);
      taken = free_encoders.back();
      free_encoders.pop_back();
    }
    struct Return {
      std::mutex& mu;
      std::vector<OnnxEncoder*>& pool;
      OnnxEncoder* e;
      ~Return() {
        std::lock_guard<std::mutex> lock(mu);
        pool.push_back(e);
      }
    } give_back{pool_mu, free_encoders, taken};
    const OnnxEncoder& enc = *taken;
    const FileJob& job = jobs[static_cast<size_t>(j)];
    const std::string src = dataset_dir + "/" + job.rel;
    const std::string stamp = stamp_of(src);
    const std::string out = features_path(dataset_dir, job.rel);
    const auto meta = wanted_metadata(enc, o, job.rel, stamp);
    if (up_to_date(out, meta)) {
      ++done;
      return;
    }
    nn::SafetensorsFile f;
    f.metadata = meta;
    // Opening, reading and closing take turns under the process-wide hdf5_mu; the encoding
    // runs side by side.
    std::unique_ptr<data::TrajectoryFileReader> reader;
    {
      std::lock_guard<std::mutex> lock(hdf5_mu);
      reader = std::make_unique<data::TrajectoryFileReader>(src);
    }
    struct Close {
      std::mutex& mu;
      std::unique_ptr<data::TrajectoryFileReader>& r;
      ~Close() {
        std::lock_guard<std::mutex> lock(mu);
        r.reset();
      }
    } close{hdf5_mu, reader};
    for (const std::string& group : job.groups) {
      data::Trajectory t;
      {
        std::lock_guard<std::mutex> lock(hdf5_mu);
        t = reader->read(group, data::kObs | data::kObsSam);
      }
      for (const char* field : {"obs", "obs_sam"}) {
        const std::vector<uint8_t>& px = std::string(field) == "obs" ? t.obs : t.obs_sam;
        if (px.empty()) continue;
        const std::string where = src + " " + group + " " + field;
        std::vector<float> feat;
        feat.reserve(static_cast<size_t>(t.T) * enc.tokens() * enc.dim());
        const size_t frame = static_cast<size_t>(t.H) * t.W * 3;
        for (int b = 0; b < t.T; b += o.batch) {
          const int n = std::min(o.batch, t.T - b);
          const std::vector<float> part = enc.encode(px.data() + b * frame, n, t.H, t.W, where);
          feat.insert(feat.end(), part.begin(), part.end());
        }
        frames += t.T;
        f.tensors.push_back(
            nn::f32_tensor(group + "/" + field, {t.T, enc.tokens(), enc.dim()}, feat.data()));
      }
    }
    io::make_dirs(fs::path(out).parent_path().string());
    nn::write_safetensors(out, f);
    ++written;
  });
  r.written = written;
  r.already_done = done;
  r.frames = frames;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace laof::features
