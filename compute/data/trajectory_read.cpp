// Reading trajectory files (trajectory_file.h): checked types and shapes, errors naming the
// file, group and field.
#include <algorithm>
#include <filesystem>
#include <new>
#include <stdexcept>

#include "data/h5.h"
#include "data/trajectory_file.h"

namespace laof::data {

using h5::Handle;
using h5::Where;

namespace {

constexpr uint64_t kMaxBytes = 1ull << 35;  // 32 GiB: more than this in one field is corrupt

// Parses "demo<N>" (N >= 0, digits only); -1 otherwise.
long long demo_number(const std::string& g) {
  if (g.size() <= 4 || g.compare(0, 4, "demo") != 0) return -1;
  long long n = 0;
  for (size_t i = 4; i < g.size(); ++i) {
    if (g[i] < '0' || g[i] > '9' || n > (1ll << 40)) return -1;
    n = n * 10 + (g[i] - '0');
  }
  return n;
}

std::string dims_text(const std::vector<int64_t>& d) {
  std::string s = "(";
  for (size_t i = 0; i < d.size(); ++i) {
    if (i) s.push_back(',');
    s.append(std::to_string(d[i]));
  }
  s.append(d.size() == 1 ? ",)" : ")");
  return s;
}

enum class Kind { kU8, kInt, kFloat, kBool };

const char* kind_name(Kind k) {
  switch (k) {
    case Kind::kU8:
      return "uint8";
    case Kind::kInt:
      return "an integer type";
    case Kind::kFloat:
      return "a float type";
    default:
      return "bool (h5py's enum over int8) or a 1-byte integer";
  }
}

// Checks the file type of a dataset against a kind; returns the memory type to read with
// (owned by `mem` when it had to be created).
hid_t memory_type(hid_t ftype, Kind kind, hid_t native_int, Handle& mem, const Where& w) {
  const H5T_class_t cls = H5Tget_class(ftype);
  const size_t size = H5Tget_size(ftype);
  auto wrong = [&]() {
    h5::fail(w, std::string("expected ") + kind_name(kind) + ", found " + h5::describe_type(ftype));
  };
  switch (kind) {
    case Kind::kU8:
      if (cls != H5T_INTEGER || size != 1 || H5Tget_sign(ftype) != H5T_SGN_NONE) wrong();
      return H5T_NATIVE_UINT8;
    case Kind::kInt:
      if (cls != H5T_INTEGER || size > 8) wrong();
      return native_int;
    case Kind::kFloat:
      if (cls != H5T_FLOAT || (size != 4 && size != 8 && size != 2)) wrong();
      return H5T_NATIVE_FLOAT;
    case Kind::kBool:
      if (cls == H5T_INTEGER && size == 1)
        return H5Tget_sign(ftype) == H5T_SGN_2 ? H5T_NATIVE_INT8 : H5T_NATIVE_UINT8;
      if (cls == H5T_ENUM && size == 1) {
        const int n = H5Tget_nmembers(ftype);
        if (n < 1 || n > 2) wrong();
        for (int i = 0; i < n; ++i) {
          uint8_t v = 0xff;
          if (H5Tget_member_value(ftype, static_cast<unsigned>(i), &v) < 0 || v > 1) wrong();
        }
        mem = Handle(H5Tget_native_type(ftype, H5T_DIR_ASCEND), H5Tclose);
        if (!mem.valid()) h5::fail(w, "cannot map the enum type (" + h5::last_error() + ")");
        return mem.get();
      }
      wrong();
  }
  return -1;
}

struct Group {
  const std::string& file;
  const std::string& name;
  hid_t id;
  Where at(const std::string& field) const { return {file, name, field}; }
};

// Opens a dataset, checks its type and that its dims match `want` (-1: any; the trailing
// `optional_one` lets (T,) also be stored as (T,1)), returns the dims.
struct Opened {
  Handle ds;
  std::vector<int64_t> dims;
  hid_t mem = -1;
  Handle mem_owner;
};

Opened open_checked(const Group& g, const std::string& field, Kind kind, hid_t native_int,
                    const std::vector<int64_t>& want, bool allow_trailing_one) {
  const Where w = g.at(field);
  Opened o;
  o.ds = h5::dataset_open(g.id, field, w);
  Handle ft = h5::type_of(o.ds.get(), w);
  o.mem = memory_type(ft.get(), kind, native_int, o.mem_owner, w);
  o.dims = h5::dims_of(o.ds.get(), w);
  std::vector<int64_t> d = o.dims;
  if (allow_trailing_one && d.size() == want.size() + 1 && d.back() == 1) d.pop_back();
  bool ok = d.size() == want.size();
  for (size_t i = 0; ok && i < d.size(); ++i) ok = want[i] < 0 || want[i] == d[i];
  if (!ok) {
    std::string expect = "(";
    for (size_t i = 0; i < want.size(); ++i) {
      if (i) expect.push_back(',');
      expect.append(want[i] < 0 ? std::string("*") : std::to_string(want[i]));
    }
    expect.append(want.size() == 1 ? ",)" : ")");
    h5::fail(w, "expected shape " + expect + ", found " + dims_text(o.dims));
  }
  o.dims = d;
  return o;
}

uint64_t element_count(const std::vector<int64_t>& d) {
  uint64_t n = 1;
  for (int64_t x : d) {
    if (x < 0) return 0;
    if (x != 0 && n > kMaxBytes / static_cast<uint64_t>(x)) return kMaxBytes + 1;
    n *= static_cast<uint64_t>(x);
  }
  return n;
}

template <class T>
void read_all(const Group& g, const std::string& field, Opened& o, std::vector<T>& out) {
  const Where w = g.at(field);
  const uint64_t n = element_count(o.dims);
  if (n * sizeof(T) > kMaxBytes) h5::fail(w, "is too large to read (" + dims_text(o.dims) + ")");
  // A chunked, compressed dataset that claims far more data than it stores is corrupt (gzip
  // cannot compress beyond ~1032:1) or was never written.
  const hsize_t stored = H5Dget_storage_size(o.ds.get());
  const uint64_t raw = n * sizeof(T);
  if (raw > (1u << 20) && static_cast<uint64_t>(stored) * 1100 < raw)
    h5::fail(w, "claims " + std::to_string(raw) + " bytes but stores only " +
                    std::to_string(stored) + " (corrupt or never written)");
  // Nor can it store more than the file holds (a forged or truncated header; found by
  // tests/fuzz): checked before the allocation below.
  std::error_code ec;
  const uint64_t file_bytes = std::filesystem::file_size(g.file, ec);
  if (!ec && static_cast<uint64_t>(stored) > file_bytes)
    h5::fail(w, "claims " + std::to_string(stored) + " stored bytes in a file of " +
                    std::to_string(file_bytes) + " (corrupt)");
  try {
    out.resize(static_cast<size_t>(n));
  } catch (const std::bad_alloc&) {
    h5::fail(w, "out of memory reading " + dims_text(o.dims));
  }
  if (n == 0) return;
  if (H5Dread(o.ds.get(), o.mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
    h5::fail(w, "cannot read the data (" + h5::last_error() + ")");
}

void check_bool(const Group& g, const std::string& field, std::vector<uint8_t>& v) {
  for (size_t i = 0; i < v.size(); ++i)
    if (v[i] > 1)
      h5::fail(g.at(field), "value " + std::to_string(static_cast<int>(static_cast<int8_t>(v[i]))) +
                                " at step " + std::to_string(i) + " is not 0 or 1");
}

}  // namespace

// ---------------------------------------------------------------- reader

bool GroupInfo::has(const std::string& field) const {
  return std::any_of(datasets.begin(), datasets.end(),
                     [&](const DatasetInfo& d) { return d.name == field; });
}

struct TrajectoryFileReader::Impl {
  std::string path;
  Handle file;
  std::vector<std::string> groups;

  Handle open_group(const std::string& g) const {
    const Where w{path, g, ""};
    const htri_t e = H5Lexists(file.get(), g.c_str(), H5P_DEFAULT);
    if (e < 0) h5::fail(w, "cannot look the group up (" + h5::last_error() + ")");
    if (e == 0) h5::fail(w, "no such group");
    return h5::group_open(file.get(), g, w);
  }
};

TrajectoryFileReader::TrajectoryFileReader(const std::string& path)
    : impl_(std::make_unique<Impl>()) {
  h5::quiet();
  impl_->path = path;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    h5::fail({path, "", ""}, ec ? ec.message() : "no such file");
  impl_->file = h5::file_open_ro(path);
  std::vector<std::pair<long long, std::string>> demos;
  for (std::string& g : h5::child_groups(impl_->file.get(), {path, "", ""})) {
    const long long n = demo_number(g);
    if (n >= 0) demos.emplace_back(n, std::move(g));
  }
  std::sort(demos.begin(), demos.end());
  for (auto& d : demos) impl_->groups.push_back(std::move(d.second));
}

TrajectoryFileReader::~TrajectoryFileReader() = default;
TrajectoryFileReader::TrajectoryFileReader(TrajectoryFileReader&&) noexcept = default;
TrajectoryFileReader& TrajectoryFileReader::operator=(TrajectoryFileReader&&) noexcept = default;

const std::string& TrajectoryFileReader::path() const {
  return impl_->path;
}
const std::vector<std::string>& TrajectoryFileReader::groups() const {
  return impl_->groups;
}

Attributes TrajectoryFileReader::attributes() const {
  h5::quiet();
  Attributes a;
  for (auto& [k, v] : h5::read_attributes(impl_->file.get(), {impl_->path, "", ""})) a[k] = v;
  return a;
}

GroupInfo TrajectoryFileReader::inspect(const std::string& group) const {
  h5::quiet();
  Handle g = impl_->open_group(group);
  const Group gr{impl_->path, group, g.get()};
  GroupInfo info;
  info.name = group;
  for (const std::string& name : h5::child_datasets(g.get(), gr.at(""))) {
    Handle ds = h5::dataset_open(g.get(), name, gr.at(name));
    Handle t = h5::type_of(ds.get(), gr.at(name));
    info.datasets.push_back({name, h5::dims_of(ds.get(), gr.at(name)), h5::describe_type(t.get())});
  }
  for (auto& [k, v] : h5::read_attributes(g.get(), gr.at(""))) info.attributes[k] = v;
  // Shapes as read() checks them.
  if (!h5::has_dataset(g.get(), "obs", gr.at("obs"))) h5::fail(gr.at("obs"), "missing");
  Opened obs = open_checked(gr, "obs", Kind::kU8, H5T_NATIVE_UINT8, {-1, -1, -1, 3}, false);
  info.T = obs.dims[0];
  info.H = static_cast<int>(obs.dims[1]);
  info.W = static_cast<int>(obs.dims[2]);
  if (info.T < 1) h5::fail(gr.at("obs"), "is empty (T = 0)");
  if (h5::has_dataset(g.get(), "actions", gr.at("actions"))) {
    Opened a = open_checked(gr, "actions", Kind::kFloat, H5T_NATIVE_FLOAT, {info.T, -1}, false);
    info.action_dim = static_cast<int>(a.dims[1]);
  }
  return info;
}

FileInfo TrajectoryFileReader::inspect_all() const {
  FileInfo f;
  f.path = impl_->path;
  f.attributes = attributes();
  for (const std::string& g : impl_->groups) f.groups.push_back(inspect(g));
  return f;
}

Trajectory TrajectoryFileReader::read(const std::string& group, unsigned fields) const {
  h5::quiet();
  Handle g = impl_->open_group(group);
  const Group gr{impl_->path, group, g.get()};
  auto has = [&](const char* f) { return h5::has_dataset(g.get(), f, gr.at(f)); };
  Trajectory t;
  if (!has("obs")) h5::fail(gr.at("obs"), "missing");
  Opened obs = open_checked(gr, "obs", Kind::kU8, H5T_NATIVE_UINT8, {-1, -1, -1, 3}, false);
  if (obs.dims[0] < 1) h5::fail(gr.at("obs"), "is empty (T = 0)");
  if (obs.dims[1] > 16384 || obs.dims[2] > 16384 || obs.dims[1] < 1 || obs.dims[2] < 1)
    h5::fail(gr.at("obs"), "has an implausible frame size " + dims_text(obs.dims));
  if (obs.dims[0] > (1ll << 31)) h5::fail(gr.at("obs"), "has an implausible length");
  t.T = static_cast<int>(obs.dims[0]);
  t.H = static_cast<int>(obs.dims[1]);
  t.W = static_cast<int>(obs.dims[2]);
  const int64_t T = t.T, H = t.H, W = t.W;
  if (fields & kObs) read_all(gr, "obs", obs, t.obs);

  const bool has_ta = has("ta"), has_actions = has("actions");
  if (!has_ta && !has_actions) h5::fail(gr.at("ta"), "missing (neither 'ta' nor 'actions')");
  if (has_ta) {
    Opened o = open_checked(gr, "ta", Kind::kInt, H5T_NATIVE_INT64, {T}, true);
    if (fields & kActions) read_all(gr, "ta", o, t.ta);
  }
  if (has_actions) {
    Handle probe = h5::dataset_open(g.get(), "actions", gr.at("actions"));
    const size_t rank = h5::dims_of(probe.get(), gr.at("actions")).size();
    probe.reset();
    Opened o = rank == 1
                   ? open_checked(gr, "actions", Kind::kFloat, H5T_NATIVE_FLOAT, {T}, false)
                   : open_checked(gr, "actions", Kind::kFloat, H5T_NATIVE_FLOAT, {T, -1}, false);
    t.action_dim = rank == 1 ? 1 : static_cast<int>(o.dims[1]);
    if (t.action_dim < 1) h5::fail(gr.at("actions"), "has no action dimensions");
    if (fields & kActions) read_all(gr, "actions", o, t.actions);
  }
  if (!has("done")) h5::fail(gr.at("done"), "missing");
  {
    Opened o = open_checked(gr, "done", Kind::kBool, H5T_NATIVE_UINT8, {T}, true);
    if (fields & kDone) {
      read_all(gr, "done", o, t.done);
      check_bool(gr, "done", t.done);
    }
  }
  if (!has("rewards")) h5::fail(gr.at("rewards"), "missing");
  {
    Opened o = open_checked(gr, "rewards", Kind::kFloat, H5T_NATIVE_FLOAT, {T}, true);
    if (fields & (kRewards | kEpReturns)) read_all(gr, "rewards", o, t.rewards);
  }
  if (has("ep_returns")) {
    Opened o = open_checked(gr, "ep_returns", Kind::kFloat, H5T_NATIVE_FLOAT, {T}, true);
    if (fields & kEpReturns) read_all(gr, "ep_returns", o, t.ep_returns);
  } else if (fields & kEpReturns) {
    float sum = 0;
    for (float r : t.rewards) sum += r;
    t.ep_returns.assign(static_cast<size_t>(T), sum);
  }
  if (!(fields & kRewards)) t.rewards.clear();
  if (has("gt_mask")) {
    Opened o = open_checked(gr, "gt_mask", Kind::kU8, H5T_NATIVE_UINT8, {T, H, W}, true);
    if (fields & kGtMask) read_all(gr, "gt_mask", o, t.gt_mask);
  }
  if (has("gt_flow")) {
    Opened o = open_checked(gr, "gt_flow", Kind::kFloat, H5T_NATIVE_FLOAT, {T, H, W, 2}, false);
    if (fields & kGtFlow) read_all(gr, "gt_flow", o, t.gt_flow);
  }
  if (has("obs_of")) {
    Opened o = open_checked(gr, "obs_of", Kind::kU8, H5T_NATIVE_UINT8, {T, H, W, 3}, false);
    if (fields & kObsOf) read_all(gr, "obs_of", o, t.obs_of);
  }
  if (has("obs_sam")) {
    Opened o = open_checked(gr, "obs_sam", Kind::kU8, H5T_NATIVE_UINT8, {T, H, W, 3}, false);
    if (fields & kObsSam) read_all(gr, "obs_sam", o, t.obs_sam);
  }
  if (has("mask_nums")) {
    Opened o = open_checked(gr, "mask_nums", Kind::kInt, H5T_NATIVE_INT8, {T}, true);
    if (fields & kMaskNums) read_all(gr, "mask_nums", o, t.mask_nums);
  }
  if (has("obs_render")) {
    Opened o = open_checked(gr, "obs_render", Kind::kU8, H5T_NATIVE_UINT8, {T, -1, -1, 3}, false);
    if (o.dims[1] != o.dims[2] || o.dims[1] < 1 || o.dims[1] > 16384)
      h5::fail(gr.at("obs_render"), "expected square frames, found " + dims_text(o.dims));
    t.render_size = static_cast<int>(o.dims[1]);
    if (fields & kObsRender) read_all(gr, "obs_render", o, t.obs_render);
  }
  for (auto& [k, v] : h5::read_attributes(g.get(), gr.at(""))) {
    if (k == "instruction")
      t.instruction = v;
    else
      t.attributes[k] = v;
  }
  return t;
}

void TrajectoryFileReader::read_frames(const std::string& group, const std::string& field,
                                       int64_t t0, int64_t n, uint8_t* out) const {
  h5::quiet();
  Handle g = impl_->open_group(group);
  const Group gr{impl_->path, group, g.get()};
  const Where w = gr.at(field);
  if (!h5::has_dataset(g.get(), field, w)) h5::fail(w, "missing");
  Opened o = open_checked(
      gr, field, Kind::kU8, H5T_NATIVE_UINT8,
      field == "gt_mask" ? std::vector<int64_t>{-1, -1, -1} : std::vector<int64_t>{-1, -1, -1, 3},
      field == "gt_mask");
  if (t0 < 0 || n < 0 || t0 + n > o.dims[0])
    h5::fail(w, "frames [" + std::to_string(t0) + ", " + std::to_string(t0 + n) + ") are outside " +
                    dims_text(o.dims));
  if (n == 0) return;
  std::vector<hsize_t> start(o.dims.size(), 0), count(o.dims.begin(), o.dims.end());
  Handle fs = h5::space_of(o.ds.get(), w);
  const int file_rank = H5Sget_simple_extent_ndims(fs.get());
  start.resize(static_cast<size_t>(file_rank), 0);
  count.resize(static_cast<size_t>(file_rank), 1);
  start[0] = static_cast<hsize_t>(t0);
  count[0] = static_cast<hsize_t>(n);
  h5::check(
      H5Sselect_hyperslab(fs.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
      w, "selecting frames");
  Handle ms(H5Screate_simple(file_rank, count.data(), nullptr), H5Sclose);
  if (!ms.valid()) h5::fail(w, "H5Screate_simple failed (" + h5::last_error() + ")");
  if (H5Dread(o.ds.get(), o.mem, ms.get(), fs.get(), H5P_DEFAULT, out) < 0)
    h5::fail(w, "cannot read frames (" + h5::last_error() + ")");
}

FileInfo inspect_file(const std::string& path) {
  return TrajectoryFileReader(path).inspect_all();
}

Trajectory read_trajectory(const std::string& path, const std::string& group, unsigned fields) {
  return TrajectoryFileReader(path).read(group, fields);
}

}  // namespace laof::data
