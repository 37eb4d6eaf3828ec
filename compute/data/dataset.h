#pragma once
// A dataset: a directory of trajectory files (trajectory_file.h), split into train and test by
// trajectory, described by a manifest `dataset.json`:
//
//   {
//     "format": "laof-dataset", "version": 1,
//     "env": "fish", "seed": 1,
//     "knobs": {"obs_size": "64", ...},               // strings, as envs::knobs_to_map
//     "generator": {"epsilon": "0.1", ...},           // strings, free-form
//     "return_levels": {"random": 1.5, "expert": 14.2, "episodes": 32},   // optional
//     "files": [
//       {"path": "train-00000.hdf5", "split": "train",
//        "trajectories": [{"group": "demo1", "T": 181, "return": 7, "episode": 0}, ...]},
//       ...]
//   }
//
// A directory without a manifest (the paper's files) is scanned instead: every *.hdf5 / *.h5
// file in name order, split "test" when its name contains "test", else "train"; T is read
// from each group's obs shape. The manifest is written atomically (temporary file + rename).
// The flow job may rewrite files with more datasets; the manifest stays valid (same groups).
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "data/json.h"
#include "data/trajectory.h"
#include "data/trajectory_file.h"

namespace laof::data {

inline constexpr const char* kManifestName = "dataset.json";

struct TrajectoryRef {
  size_t file = 0;    // index into Manifest::files
  std::string group;  // "demoK"
  int64_t T = 0;
  double ret = std::numeric_limits<double>::quiet_NaN();  // episode return, if known
  int64_t episode = -1;  // the generator's episode number, if known
};

struct ManifestFile {
  std::string path;   // relative to the dataset directory
  std::string split;  // "train" or "test"
  std::vector<TrajectoryRef> trajectories;
};

struct Manifest {
  std::string env;
  uint64_t seed = 0;
  Attributes knobs, generator;
  bool has_return_levels = false;
  double random_return = 0, expert_return = 0;
  int return_episodes = 0;
  std::vector<ManifestFile> files;
  bool scanned = false;  // built by scanning a directory without a manifest
};

Json manifest_to_json(const Manifest& m);
// Throws std::runtime_error naming `where` and the member on a malformed manifest.
Manifest manifest_from_json(const Json& j, const std::string& where);
void write_manifest(const std::string& dir, const Manifest& m);
Manifest read_manifest(const std::string& path);

class Dataset {
 public:
  // Reads <dir>/dataset.json, or scans the directory when there is none. Throws
  // std::runtime_error naming the directory / file on errors.
  static Dataset open(const std::string& dir);

  const std::string& dir() const { return dir_; }
  const Manifest& manifest() const { return m_; }
  // The trajectories of a split ("train", "test"; "" = all), in manifest order.
  std::vector<TrajectoryRef> trajectories(const std::string& split = "") const;
  int64_t frames(const std::string& split = "") const;
  std::string path_of(const TrajectoryRef& r) const;
  std::string path_of(const ManifestFile& f) const;
  Trajectory read(const TrajectoryRef& r, unsigned fields = kAllFields) const;

 private:
  std::string dir_;
  Manifest m_;
};

}  // namespace laof::data
