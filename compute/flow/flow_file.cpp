#include "flow/flow_file.h"

#include <hdf5.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <set>
#include <stdexcept>
#include <utility>

#include "data/trajectory_file.h"

namespace laof::flow {
namespace {

// Minimal RAII for the handles used here.
class H {
 public:
  using Closer = herr_t (*)(hid_t);
  H(hid_t id, Closer c) : id_(id), close_(c) {}
  ~H() {
    if (id_ >= 0) close_(id_);
  }
  H(const H&) = delete;
  H& operator=(const H&) = delete;
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }
  herr_t close() {
    const herr_t rc = id_ >= 0 ? close_(id_) : 0;
    id_ = -1;
    return rc;
  }

 private:
  hid_t id_;
  Closer close_;
};

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  throw std::runtime_error(where + ": " + what);
}
void check(herr_t rc, const std::string& where, const char* what) {
  if (rc < 0) fail(where, std::string(what) + " failed");
}

bool is_flow_field(const std::string& n) {
  return n == "obs_of" || n == "obs_sam" || n == "mask_nums";
}

std::vector<std::string> children(hid_t loc, const std::string& where) {
  std::vector<std::string> names;
  auto cb = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
    static_cast<std::vector<std::string>*>(data)->emplace_back(name);
    return 0;
  };
  hsize_t idx = 0;
  check(H5Literate(loc, H5_INDEX_NAME, H5_ITER_INC, &idx, cb, &names), where, "H5Literate");
  return names;
}

bool is_group(hid_t loc, const std::string& name) {
  H5O_info_t info;
  if (H5Oget_info_by_name(loc, name.c_str(), &info, H5P_DEFAULT) < 0) return false;
  return info.type == H5O_TYPE_GROUP;
}

// Copies every attribute of `from` to `to`, except the names in `skip`.
void copy_attributes(hid_t from, hid_t to, const std::set<std::string>& skip,
                     const std::string& where) {
  struct Ctx {
    hid_t to;
    const std::set<std::string>* skip;
    bool failed = false;
  } ctx{to, &skip};
  auto cb = [](hid_t loc, const char* name, const H5A_info_t*, void* data) -> herr_t {
    auto* c = static_cast<Ctx*>(data);
    if (c->skip->count(name)) return 0;
    H a(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose);
    if (!a.ok()) return -1;
    H type(H5Aget_type(a.get()), H5Tclose), space(H5Aget_space(a.get()), H5Sclose);
    if (!type.ok() || !space.ok()) return -1;
    const hssize_t n = H5Sget_simple_extent_npoints(space.get());
    const size_t size = H5Tget_size(type.get());
    if (n < 0 || size == 0) return -1;
    std::vector<unsigned char> buf(static_cast<size_t>(std::max<hssize_t>(n, 1)) * size);
    if (H5Aread(a.get(), type.get(), buf.data()) < 0) return -1;
    H out(H5Acreate2(c->to, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    const bool ok = out.ok() && H5Awrite(out.get(), type.get(), buf.data()) >= 0;
    const bool vlen =
        H5Tdetect_class(type.get(), H5T_VLEN) > 0 ||
        (H5Tget_class(type.get()) == H5T_STRING && H5Tis_variable_str(type.get()) > 0);
    if (vlen) H5Dvlen_reclaim(type.get(), space.get(), H5P_DEFAULT, buf.data());
    return ok ? 0 : -1;
  };
  hsize_t idx = 0;
  if (H5Aiterate2(from, H5_INDEX_NAME, H5_ITER_INC, &idx, cb, &ctx) < 0)
    fail(where, "cannot copy attributes");
}

void write_string_attr(hid_t loc, const std::string& name, const std::string& value,
                       const std::string& where) {
  H type(H5Tcopy(H5T_C_S1), H5Tclose);
  check(H5Tset_size(type.get(), H5T_VARIABLE), where, "H5Tset_size");
  check(H5Tset_cset(type.get(), H5T_CSET_UTF8), where, "H5Tset_cset");
  H space(H5Screate(H5S_SCALAR), H5Sclose);
  if (H5Aexists(loc, name.c_str()) > 0) check(H5Adelete(loc, name.c_str()), where, "H5Adelete");
  H a(H5Acreate2(loc, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!a.ok()) fail(where, "cannot create attribute '" + name + "'");
  const char* p = value.c_str();
  check(H5Awrite(a.get(), type.get(), &p), where, "H5Awrite");
}

// laof_data's layout: chunks of whole rows of the trailing dimensions, about 64 KiB, at most 8
// rows for images (16384 otherwise), gzip 4.
void write_dataset(hid_t group, const std::string& name, hid_t type,
                   const std::vector<hsize_t>& dims, const void* data, const std::string& where) {
  H space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
  H dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  std::vector<hsize_t> chunk = dims;
  hsize_t row = H5Tget_size(type);
  for (size_t i = 1; i < dims.size(); ++i) row *= dims[i];
  const hsize_t max_rows = dims.size() > 2 ? 8 : 16384;
  chunk[0] =
      std::min(std::clamp<hsize_t>((64 * 1024) / std::max<hsize_t>(row, 1), 1, max_rows), dims[0]);
  check(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), where,
        "H5Pset_chunk");
  check(H5Pset_deflate(dcpl.get(), 4), where, "H5Pset_deflate");
  H ds(H5Dcreate2(group, name.c_str(), type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
       H5Dclose);
  if (!ds.ok()) fail(where + ", field '" + name + "'", "cannot create the dataset");
  check(H5Dwrite(ds.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data),
        where + ", field '" + name + "'", "H5Dwrite");
}

// obs dims of a group: (T, H, W, 3).
std::vector<hsize_t> obs_dims(hid_t group, const std::string& where) {
  H ds(H5Dopen2(group, "obs", H5P_DEFAULT), H5Dclose);
  if (!ds.ok()) fail(where, "no obs");
  H space(H5Dget_space(ds.get()), H5Sclose);
  hsize_t d[4] = {0, 0, 0, 0};
  if (H5Sget_simple_extent_ndims(space.get()) != 4 ||
      H5Sget_simple_extent_dims(space.get(), d, nullptr) < 0)
    fail(where, "obs is not (T,H,W,3)");
  return {d[0], d[1], d[2], d[3]};
}

}  // namespace

SourceInfo inspect_source(const std::string& path) {
  SourceInfo s;
  s.path = path;
  const data::TrajectoryFileReader r(path);
  s.groups = r.groups();
  s.attributes = r.attributes();
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw std::runtime_error(path + ": cannot stat");
  s.stamp =
      std::to_string(st.st_size) + ":" +
      std::to_string(static_cast<int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec);
  return s;
}

struct FlowSourceReader::Impl {
  data::TrajectoryFileReader reader;
  unsigned fields = data::kObs;
  bool want_render = false;
  explicit Impl(const std::string& path) : reader(path) {}
};

FlowSourceReader::FlowSourceReader(const std::string& path, const FlowSettings& s)
    : impl_(std::make_unique<Impl>(path)) {
  if (s.estimator == "oracle") impl_->fields |= data::kGtFlow;
  if (parse_mask_spec(s.mask, s.min_area).kind == MaskSpec::Kind::kGroundTruth)
    impl_->fields |= data::kGtMask;
  impl_->want_render = s.scale != 1 && s.estimator != "oracle";
}

FlowSourceReader::~FlowSourceReader() = default;

data::Trajectory FlowSourceReader::read(const std::string& group) const {
  unsigned fields = impl_->fields;
  if (impl_->want_render && impl_->reader.inspect(group).has("obs_render"))
    fields |= data::kObsRender;
  return impl_->reader.read(group, fields);
}

std::vector<data::Trajectory> read_for_flow(const std::string& path,
                                            const std::vector<std::string>& groups, int begin,
                                            int end, const FlowSettings& s) {
  const FlowSourceReader r(path, s);
  std::vector<data::Trajectory> out;
  for (int i = begin; i < end; ++i) out.push_back(r.read(groups[static_cast<size_t>(i)]));
  return out;
}

void write_flow_outputs(const SourceInfo& srcinfo,
                        const std::function<const TrajectoryFlow&(size_t)>& flow_of,
                        const data::Attributes& attrs) {
  const std::string& path = srcinfo.path;
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::filesystem::path p(path);
  // (appended piece by piece: GCC 12 -O3 reports a false -Wrestrict for "." + std::string)
  std::string tmp_name = ".";
  tmp_name += p.filename().string();
  tmp_name += ".flow-tmp.";
  tmp_name += std::to_string(::getpid());
  const std::string tmp = (p.parent_path() / tmp_name).string();
  std::filesystem::remove(tmp);
  try {
    H fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    H5Pset_file_locking(fapl.get(), false, true);
    H src(H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get()), H5Fclose);
    if (!src.ok()) fail(path, "cannot open as HDF5");
    H dst(H5Fcreate(tmp.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, fapl.get()), H5Fclose);
    if (!dst.ok()) fail(tmp, "cannot create");
    const std::set<std::string> traj(srcinfo.groups.begin(), srcinfo.groups.end());
    std::vector<size_t> order(srcinfo.groups.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    // Trajectory groups in the order of srcinfo.groups (numeric), other objects first.
    for (const std::string& name : children(src.get(), path)) {
      if (traj.count(name) && is_group(src.get(), name)) continue;
      check(H5Ocopy(src.get(), name.c_str(), dst.get(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT),
            path + ": object '" + name + "'", "H5Ocopy");
    }
    H u8(H5Tcopy(H5T_NATIVE_UINT8), H5Tclose), i8(H5Tcopy(H5T_NATIVE_INT8), H5Tclose);
    for (size_t i = 0; i < srcinfo.groups.size(); ++i) {
      const std::string& g = srcinfo.groups[i];
      const std::string where = path + ": group '" + g + "'";
      H sg(H5Gopen2(src.get(), g.c_str(), H5P_DEFAULT), H5Gclose);
      if (!sg.ok()) fail(where, "cannot open group");
      H dg(H5Gcreate2(dst.get(), g.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
      if (!dg.ok()) fail(tmp, "cannot create group '" + g + "'");
      copy_attributes(sg.get(), dg.get(), {}, where);
      for (const std::string& c : children(sg.get(), where)) {
        if (is_flow_field(c)) continue;
        check(H5Ocopy(sg.get(), c.c_str(), dg.get(), c.c_str(), H5P_DEFAULT, H5P_DEFAULT),
              where + ", field '" + c + "'", "H5Ocopy");
      }
      const std::vector<hsize_t> d = obs_dims(sg.get(), where);
      const TrajectoryFlow& f = flow_of(i);
      const size_t frames = static_cast<size_t>(d[0] * d[1] * d[2] * d[3]);
      if (f.obs_of.size() != frames || f.obs_sam.size() != frames || f.mask_nums.size() != d[0])
        fail(where, "flow outputs do not match obs (T,H,W,3)");
      write_dataset(dg.get(), "obs_of", u8.get(), d, f.obs_of.data(), where);
      write_dataset(dg.get(), "obs_sam", u8.get(), d, f.obs_sam.data(), where);
      write_dataset(dg.get(), "mask_nums", i8.get(), {d[0]}, f.mask_nums.data(), where);
    }
    std::set<std::string> skip;
    for (const auto& [k, v] : attrs) skip.insert(k);
    copy_attributes(src.get(), dst.get(), skip, path);
    for (const auto& [k, v] : attrs) write_string_attr(dst.get(), k, v, tmp);
    src.close();
    if (dst.close() < 0) fail(tmp, "closing the file failed");
    data::atomic_rename(tmp, path);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
}

}  // namespace laof::flow
