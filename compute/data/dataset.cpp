#include "data/dataset.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <stdexcept>
#include <utility>

#include "io/atomic_file.h"
#include "nn/rng.h"

namespace laof::data {

namespace fs = std::filesystem;

namespace {
using io::get_double;
using io::get_i64;
using io::get_string;
using io::member;
}  // namespace

Json manifest_to_json(const Manifest& m) {
  Json j = Json::object();
  j["format"] = "laof-dataset";
  j["version"] = 1;
  j["env"] = m.env;
  j["seed"] = m.seed;
  auto strings = [](const Attributes& a) {
    Json o = Json::object();
    for (const auto& [k, v] : a) o[k] = v;
    return o;
  };
  j["knobs"] = strings(m.knobs);
  j["generator"] = strings(m.generator);
  if (m.has_return_levels)
    j["return_levels"] = {{"random", io::number(m.random_return)},
                          {"expert", io::number(m.expert_return)},
                          {"episodes", m.return_episodes}};
  if (m.num_actions > 0) j["num_actions"] = m.num_actions;
  Json files = Json::array();
  for (const ManifestFile& f : m.files) {
    Json ts = Json::array();
    for (const TrajectoryRef& t : f.trajectories) {
      Json tj = {{"group", t.group}, {"T", t.T}};
      if (std::isfinite(t.ret)) tj["return"] = io::number(t.ret);
      if (t.episode >= 0) tj["episode"] = t.episode;
      ts.push_back(std::move(tj));
    }
    files.push_back({{"path", f.path}, {"split", f.split}, {"trajectories", std::move(ts)}});
  }
  j["files"] = std::move(files);
  return j;
}

Manifest manifest_from_json(const Json& j, const std::string& where) {
  try {
    Manifest m;
    if (get_string(member(j, "format", "manifest"), "format") != "laof-dataset")
      throw std::runtime_error("format is not 'laof-dataset'");
    const int64_t version = get_i64(member(j, "version", "manifest"), "version");
    if (version != 1) throw std::runtime_error("unsupported version " + std::to_string(version));
    m.env = get_string(member(j, "env", "manifest"), "env");
    m.seed = io::get_u64(member(j, "seed", "manifest"), "seed");
    for (const char* key : {"knobs", "generator"})
      if (const Json* o = io::find_member(j, key)) {
        if (!o->is_object()) throw std::runtime_error(std::string(key) + " is not an object");
        for (const auto& [k, v] : o->items())
          (std::string(key) == "knobs" ? m.knobs : m.generator)[k] =
              get_string(v, std::string(key) + "." + k);
      }
    if (const Json* r = io::find_member(j, "return_levels")) {
      m.has_return_levels = true;
      m.random_return = get_double(member(*r, "random", "return_levels"), "return_levels.random");
      m.expert_return = get_double(member(*r, "expert", "return_levels"), "return_levels.expert");
      m.return_episodes = static_cast<int>(
          get_i64(member(*r, "episodes", "return_levels"), "return_levels.episodes"));
    }
    if (const Json* n = io::find_member(j, "num_actions")) {
      const int64_t k = get_i64(*n, "num_actions");
      if (k < 1 || k > 1000000) throw std::runtime_error("num_actions must be in 1..1e6");
      m.num_actions = static_cast<int>(k);
    }
    const Json& files = member(j, "files", "manifest");
    if (!files.is_array()) throw std::runtime_error("files is not an array");
    std::set<std::pair<std::string, std::string>> seen;  // (path, group)
    for (size_t i = 0; i < files.size(); ++i) {
      const std::string fw = "files[" + std::to_string(i) + "]";
      const Json& fj = files[i];
      ManifestFile f;
      f.path = get_string(member(fj, "path", fw), fw + ".path");
      if (f.path.empty() || f.path.find('/') != std::string::npos || f.path[0] == '.')
        throw std::runtime_error(fw + ".path '" + f.path + "' must be a plain file name");
      f.split = get_string(member(fj, "split", fw), fw + ".split");
      if (f.split != "train" && f.split != "test")
        throw std::runtime_error(fw + ".split must be 'train' or 'test'");
      const Json& ts = member(fj, "trajectories", fw);
      if (!ts.is_array()) throw std::runtime_error(fw + ".trajectories is not an array");
      for (size_t k = 0; k < ts.size(); ++k) {
        const std::string tw = fw + ".trajectories[" + std::to_string(k) + "]";
        TrajectoryRef t;
        t.file = i;
        t.group = get_string(member(ts[k], "group", tw), tw + ".group");
        t.T = get_i64(member(ts[k], "T", tw), tw + ".T");
        if (t.T < 1) throw std::runtime_error(tw + ".T must be >= 1");
        if (!seen.emplace(f.path, t.group).second)
          throw std::runtime_error(tw + ": group '" + t.group + "' of '" + f.path +
                                   "' is listed twice (a trajectory belongs to one split)");
        if (const Json* r = io::find_member(ts[k], "return"))
          t.ret = get_double(*r, tw + ".return");
        if (const Json* e = io::find_member(ts[k], "episode"))
          t.episode = get_i64(*e, tw + ".episode");
        f.trajectories.push_back(std::move(t));
      }
      m.files.push_back(std::move(f));
    }
    return m;
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(where + ": " + e.what());
  }
}

void write_manifest(const std::string& dir, const Manifest& m) {
  const fs::path final_path = fs::path(dir) / kManifestName;
  std::string text;
  try {
    text = manifest_to_json(m).dump(1) + "\n";
  } catch (const Json::type_error& e) {  // a name that is not UTF-8
    throw std::runtime_error(final_path.string() + ": cannot write the manifest: " + e.what());
  }
  const fs::path tmp =
      fs::path(dir) / ("." + std::string(kManifestName) + ".tmp." + std::to_string(::getpid()));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(tmp.string() + ": cannot create");
    out << text;
    out.flush();
    if (!out) throw std::runtime_error(tmp.string() + ": write failed");
  }
  io::publish_file(tmp.string(), final_path.string());
}

Manifest read_manifest(const std::string& path) {
  return manifest_from_json(io::read_json_file(path), path);
}

Manifest scan_files(const std::string& dir, const std::vector<std::string>& names) {
  Manifest m;
  m.scanned = true;
  for (const std::string& n : names) {
    ManifestFile f;
    f.path = n;
    f.split = n.find("test") != std::string::npos ? "test" : "train";
    const TrajectoryFileReader r((fs::path(dir) / n).string());
    for (const std::string& g : r.groups()) {
      TrajectoryRef t;
      t.file = m.files.size();
      t.group = g;
      t.T = r.inspect(g).T;
      f.trajectories.push_back(t);
    }
    const Attributes a = r.attributes();
    if (m.env.empty())
      if (auto it = a.find("env"); it != a.end()) m.env = it->second;
    if (m.num_actions == 0)
      if (auto it = a.find("num_actions"); it != a.end()) {
        size_t used = 0;
        long long k = 0;
        try {
          k = std::stoll(it->second, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != it->second.size() || k < 1 || k > 1000000)
          throw std::runtime_error((fs::path(dir) / n).string() + ": attribute num_actions '" +
                                   it->second + "' is not an integer in 1..1e6");
        m.num_actions = static_cast<int>(k);
      }
    m.files.push_back(std::move(f));
  }
  return m;
}

Dataset Dataset::open(const std::string& dir) {
  Dataset d;
  d.dir_ = dir;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw std::runtime_error(dir + ": not a directory");
  const fs::path mp = fs::path(dir) / kManifestName;
  if (fs::exists(mp, ec)) {
    d.m_ = read_manifest(mp.string());
    return d;
  }
  // No manifest: scan the HDF5 files.
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    const std::string ext = e.path().extension().string();
    if (n.empty() || n[0] == '.' || !e.is_regular_file()) continue;
    if (ext == ".hdf5" || ext == ".h5") names.push_back(n);
  }
  if (ec) throw std::runtime_error(dir + ": cannot list: " + ec.message());
  std::sort(names.begin(), names.end());
  if (names.empty())
    throw std::runtime_error(dir + ": no " + std::string(kManifestName) +
                             " and no .hdf5 / .h5 files");
  d.m_ = scan_files(dir, names);
  return d;
}

Dataset Dataset::with_manifest(const std::string& dir, Manifest m) {
  Dataset d;
  d.dir_ = dir;
  d.m_ = std::move(m);
  for (size_t i = 0; i < d.m_.files.size(); ++i)
    for (TrajectoryRef& r : d.m_.files[i].trajectories) r.file = i;
  return d;
}

Manifest split_by_trajectory(const Manifest& m, double test_fraction, uint64_t seed) {
  constexpr uint64_t kSplitTag = 0x53504c4954ull;  // "SPLIT", as the generator's split
  if (!(test_fraction > 0 && test_fraction < 1))
    throw std::invalid_argument("split: the test fraction must be in (0, 1), got " +
                                std::to_string(test_fraction));
  size_t n = 0;
  for (const ManifestFile& f : m.files) n += f.trajectories.size();
  if (n < 2)
    throw std::invalid_argument("split: " + std::to_string(n) +
                                " trajectories cannot be split by trajectory (need at least 2)");
  auto n_test = static_cast<size_t>(std::llround(static_cast<double>(n) * test_fraction));
  n_test = std::clamp<size_t>(n_test, 1, n - 1);
  std::vector<std::pair<uint64_t, size_t>> order;
  for (size_t i = 0; i < n; ++i) order.emplace_back(nn::hash_u64(seed, uint64_t{i}, kSplitTag), i);
  std::sort(order.begin(), order.end());
  std::vector<uint8_t> is_test(n, 0);
  for (size_t k = 0; k < n_test; ++k) is_test[order[k].second] = 1;
  Manifest out = m;
  out.files.clear();
  out.scanned = false;
  size_t i = 0;
  for (const ManifestFile& f : m.files) {
    ManifestFile parts[2];  // train, test
    for (const TrajectoryRef& t : f.trajectories) parts[is_test[i++]].trajectories.push_back(t);
    for (int s = 0; s < 2; ++s) {
      if (parts[s].trajectories.empty()) continue;
      parts[s].path = f.path;
      parts[s].split = s ? "test" : "train";
      for (TrajectoryRef& t : parts[s].trajectories) t.file = out.files.size();
      out.files.push_back(std::move(parts[s]));
    }
  }
  return out;
}

std::vector<TrajectoryRef> Dataset::trajectories(const std::string& split) const {
  std::vector<TrajectoryRef> out;
  for (const ManifestFile& f : m_.files)
    if (split.empty() || f.split == split)
      for (const TrajectoryRef& t : f.trajectories) out.push_back(t);
  return out;
}

int64_t Dataset::frames(const std::string& split) const {
  int64_t n = 0;
  for (const TrajectoryRef& t : trajectories(split)) n += t.T;
  return n;
}

std::string Dataset::path_of(const ManifestFile& f) const {
  return (fs::path(dir_) / f.path).string();
}

std::string Dataset::path_of(const TrajectoryRef& r) const {
  if (r.file >= m_.files.size())
    throw std::out_of_range("Dataset: trajectory file index out of range");
  return path_of(m_.files[r.file]);
}

Trajectory Dataset::read(const TrajectoryRef& r, unsigned fields) const {
  Trajectory t = read_trajectory(path_of(r), r.group, fields);
  if (t.T != r.T)
    throw std::runtime_error(path_of(r) + ": group '" + r.group + "', field 'obs': has T = " +
                             std::to_string(t.T) + " but the manifest says " + std::to_string(r.T));
  return t;
}

}  // namespace laof::data
