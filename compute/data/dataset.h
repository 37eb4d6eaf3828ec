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
//     "num_actions": 15,                              // optional: the discrete action count
//     "files": [
//       {"path": "train-00000.hdf5", "split": "train",
//        "trajectories": [{"group": "demo1", "T": 181, "return": 7, "episode": 0}, ...]},
//       ...]
//   }
//
// Written with io/json.h, indented by one space; returns that are whole numbers are written as
// integers (io::number), as the manifests written before it had them.
//
// A directory without a manifest (the paper's files) is scanned instead: every *.hdf5 / *.h5
// file in name order, split "test" when its name contains "test", else "train"; T is read
// from each group's obs shape; env and num_actions from the first file attributes that have
// them. The manifest is written atomically (temporary file + rename). The flow job may
// rewrite files with more datasets; the manifest stays valid (same groups).
//
// A file may be listed more than once (e.g. once "train" and once "test", with different
// groups: split_by_trajectory of a single file); a (path, group) pair may not.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "data/trajectory.h"
#include "data/trajectory_file.h"
#include "io/json.h"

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
  int num_actions = 0;  // discrete action count when the dataset states it; 0: not stated
  std::vector<ManifestFile> files;
  bool scanned = false;  // built by scanning a directory without a manifest
};

using io::Json;
Json manifest_to_json(const Manifest& m);
// Throws std::runtime_error naming `where` and the member on a malformed manifest.
Manifest manifest_from_json(const Json& j, const std::string& where);
void write_manifest(const std::string& dir, const Manifest& m);
// The manifest Dataset::open builds for a directory without one, from the files `names` of
// `dir` (in this order): splits by name, T from the obs shapes, env and num_actions from the
// file attributes. scanned = true.
Manifest scan_files(const std::string& dir, const std::vector<std::string>& names);
Manifest read_manifest(const std::string& path);

// The manifest's trajectories re-split into train and test by whole trajectories: over all
// trajectories of `m` (files in order, groups in order; N of them), the round(N * fraction)
// (at least 1 when fraction > 0, at most N - 1) with the smallest hash_u64(seed, i, "SPLIT")
// (i = the trajectory's position) go to "test", the others to "train". Each file of `m`
// becomes up to two entries, its train trajectories then its test ones (empty ones left
// out), in file order; groups keep their order. A pure function of (m's trajectory list,
// fraction, seed). Throws std::invalid_argument when fraction is outside (0, 1) or there are
// fewer than 2 trajectories.
Manifest split_by_trajectory(const Manifest& m, double test_fraction, uint64_t seed);

class Dataset {
 public:
  // Reads <dir>/dataset.json, or scans the directory when there is none. Throws
  // std::runtime_error naming the directory / file on errors.
  static Dataset open(const std::string& dir);
  // A dataset in `dir` described by `m` instead of its manifest file (e.g. split in memory).
  static Dataset with_manifest(const std::string& dir, Manifest m);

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
