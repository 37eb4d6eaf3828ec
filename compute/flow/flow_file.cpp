#include "flow/flow_file.h"

#include <hdf5.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <set>
#include <stdexcept>
#include <utility>

#include "data/h5.h"
#include "data/trajectory_file.h"
#include "io/atomic_file.h"
#if LAOF_FLOW_HAVE_LIBDEFLATE
#include <libdeflate.h>
#else
#include <zlib.h>
#endif

namespace laof::flow {
namespace {

// laof_data's handle owner (data/h5.h); failures carry HDF5's own message.
using H = data::h5::Handle;

// Throws naming `where`, with the innermost message of HDF5's error stack when it has one.
[[noreturn]] void fail(const std::string& where, const std::string& what) {
  const std::string detail = data::h5::last_error();
  throw std::runtime_error(where + ": " + what +
                           (detail == "no HDF5 message" ? "" : " (" + detail + ")"));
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
    if (!a.valid()) return -1;
    H type(H5Aget_type(a.get()), H5Tclose), space(H5Aget_space(a.get()), H5Sclose);
    if (!type.valid() || !space.valid()) return -1;
    const hssize_t n = H5Sget_simple_extent_npoints(space.get());
    const size_t size = H5Tget_size(type.get());
    if (n < 0 || size == 0) return -1;
    std::vector<unsigned char> buf(static_cast<size_t>(std::max<hssize_t>(n, 1)) * size);
    if (H5Aread(a.get(), type.get(), buf.data()) < 0) return -1;
    H out(H5Acreate2(c->to, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    const bool ok = out.valid() && H5Awrite(out.get(), type.get(), buf.data()) >= 0;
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
  if (!a.valid()) fail(where, "cannot create attribute '" + name + "'");
  const char* p = value.c_str();
  check(H5Awrite(a.get(), type.get(), &p), where, "H5Awrite");
}

// The zlib stream HDF5's deflate filter (level `level`) would store for `n` bytes: compressed
// here, outside HDF5's global lock, with libdeflate when built with it (a valid zlib stream
// that any HDF5 reader decodes to the same bytes; libdeflate is about 3x faster than zlib at
// the same level), else with zlib's compress2 as HDF5 itself does.
class Deflater {
 public:
  explicit Deflater(int level) : level_(level) {
#if LAOF_FLOW_HAVE_LIBDEFLATE
    c_ = libdeflate_alloc_compressor(level);
    if (!c_) throw std::bad_alloc();
#endif
  }
  ~Deflater() {
#if LAOF_FLOW_HAVE_LIBDEFLATE
    libdeflate_free_compressor(c_);
#endif
  }
  Deflater(const Deflater&) = delete;
  Deflater& operator=(const Deflater&) = delete;
  // Returns the stream's size in out (resized), or 0 on failure.
  size_t operator()(const uint8_t* in, size_t n, std::vector<uint8_t>& out) {
#if LAOF_FLOW_HAVE_LIBDEFLATE
    out.resize(libdeflate_zlib_compress_bound(c_, n));
    const size_t got = libdeflate_zlib_compress(c_, in, n, out.data(), out.size());
#else
    uLongf got = compressBound(static_cast<uLong>(n));
    out.resize(got);
    if (compress2(out.data(), &got, in, static_cast<uLong>(n), level_) != Z_OK) got = 0;
#endif
    out.resize(got);
    return got;
  }

 private:
  int level_;
#if LAOF_FLOW_HAVE_LIBDEFLATE
  libdeflate_compressor* c_ = nullptr;
#endif
};

constexpr int kGzipLevel = 4;

// laof_data's layout: chunks of whole rows of the trailing dimensions, about 64 KiB, at most 8
// rows for images (16384 otherwise), gzip 4. Images (uint8, rank 4) are compressed chunk by
// chunk by `deflate` and stored with H5Dwrite_chunk (the dataset still declares the deflate
// filter, so the file is the same standard layout); other datasets go through H5Dwrite.
void write_dataset(hid_t group, const std::string& name, hid_t type,
                   const std::vector<hsize_t>& dims, const void* data, const std::string& where,
                   Deflater* deflate = nullptr) {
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
  check(H5Pset_deflate(dcpl.get(), kGzipLevel), where, "H5Pset_deflate");
  H ds(H5Dcreate2(group, name.c_str(), type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
       H5Dclose);
  const std::string at = where + ", field '" + name + "'";
  if (!ds.valid()) fail(at, "cannot create the dataset");
  if (!deflate || dims.size() != 4 || H5Tget_size(type) != 1 || dims[0] == 0) {
    check(H5Dwrite(ds.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), at, "H5Dwrite");
    return;
  }
  const auto* bytes = static_cast<const uint8_t*>(data);
  const size_t chunk_bytes = static_cast<size_t>(chunk[0] * row);
  std::vector<uint8_t> packed, edge;
  for (hsize_t t0 = 0; t0 < dims[0]; t0 += chunk[0]) {
    const size_t rows = static_cast<size_t>(std::min(chunk[0], dims[0] - t0));
    const uint8_t* in = bytes + static_cast<size_t>(t0 * row);
    if (rows < chunk[0]) {  // the partial last chunk is stored whole, padded with the fill value 0
      edge.assign(chunk_bytes, 0);
      std::memcpy(edge.data(), in, rows * static_cast<size_t>(row));
      in = edge.data();
    }
    if ((*deflate)(in, chunk_bytes, packed) == 0) fail(at, "compressing a chunk failed");
    const hsize_t off[4] = {t0, 0, 0, 0};
    check(H5Dwrite_chunk(ds.get(), H5P_DEFAULT, 0, off, packed.size(), packed.data()), at,
          "H5Dwrite_chunk");
  }
}

// obs dims of a group: (T, H, W, 3).
std::vector<hsize_t> obs_dims(hid_t group, const std::string& where) {
  H ds(H5Dopen2(group, "obs", H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) fail(where, "no obs");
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

namespace detail {  // named: a member of FlowSourceReader::Impl has this type

// Inflates one zlib stream (HDF5's deflate filter writes zlib format) into exactly `n` bytes;
// false when the stream is corrupt or does not hold exactly n bytes.
class Inflater {
 public:
#if LAOF_FLOW_HAVE_LIBDEFLATE
  Inflater() : d_(libdeflate_alloc_decompressor()) {
    if (!d_) throw std::bad_alloc();
  }
  ~Inflater() {
    libdeflate_free_decompressor(d_);
  }
  bool operator()(const uint8_t* in, size_t in_n, uint8_t* out, size_t n) {
    return libdeflate_zlib_decompress(d_, in, in_n, out, n, nullptr) == LIBDEFLATE_SUCCESS;
  }
#else
  bool operator()(const uint8_t* in, size_t in_n, uint8_t* out, size_t n) {
    uLongf got = static_cast<uLongf>(n);
    return uncompress(out, &got, in, static_cast<uLong>(in_n)) == Z_OK && got == n;
  }
#endif
  Inflater(const Inflater&) = delete;
  Inflater& operator=(const Inflater&) = delete;

 private:
#if LAOF_FLOW_HAVE_LIBDEFLATE
  libdeflate_decompressor* d_;
#endif
};

}  // namespace detail

struct FlowSourceReader::Impl {
  data::TrajectoryFileReader reader;
  std::string path;
  unsigned fields = data::kObs;
  bool want_render = false;
  hid_t file = -1;  // a second read-only handle for the direct chunk reads
  detail::Inflater inflate;
  std::vector<uint8_t> raw;
  explicit Impl(const std::string& p) : reader(p), path(p) {}
  ~Impl() {
    if (file >= 0) H5Fclose(file);
  }
  // obs_render by whole stored chunks; see FlowSourceReader::read.
  bool read_render_direct(const std::string& group, int T, int R, std::vector<uint8_t>& out);
};

bool FlowSourceReader::Impl::read_render_direct(const std::string& group, int T, int R,
                                                std::vector<uint8_t>& out) {
  if (file < 0) {
    H fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    H5Pset_file_locking(fapl.get(), false, true);
    file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get());
    if (file < 0) return false;
  }
  const std::string name = group + "/obs_render";
  H ds(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) return false;
  H type(H5Dget_type(ds.get()), H5Tclose), dcpl(H5Dget_create_plist(ds.get()), H5Pclose);
  if (!type.valid() || !dcpl.valid() || H5Tget_class(type.get()) != H5T_INTEGER ||
      H5Tget_size(type.get()) != 1 || H5Tget_sign(type.get()) != H5T_SGN_NONE)
    return false;
  if (H5Pget_layout(dcpl.get()) != H5D_CHUNKED) return false;
  hsize_t chunk[4] = {0, 0, 0, 0};
  if (H5Pget_chunk(dcpl.get(), 4, chunk) != 4 || chunk[0] < 1 ||
      chunk[1] != static_cast<hsize_t>(R) || chunk[2] != static_cast<hsize_t>(R) || chunk[3] != 3)
    return false;
  const int nf = H5Pget_nfilters(dcpl.get());
  if (nf < 0 || nf > 1) return false;
  if (nf == 1) {
    unsigned flags = 0, cd[8];
    size_t ncd = 8;
    if (H5Pget_filter2(dcpl.get(), 0, &flags, &ncd, cd, 0, nullptr, nullptr) != H5Z_FILTER_DEFLATE)
      return false;
  }
  const size_t frame = static_cast<size_t>(R) * static_cast<size_t>(R) * 3;
  const size_t chunk_bytes = static_cast<size_t>(chunk[0]) * frame;
  const size_t total = static_cast<size_t>(T) * frame;
  out.resize(total);  // a recycled buffer of this size is reused as it is
  std::vector<uint8_t> edge;
  for (hsize_t t0 = 0; t0 < static_cast<hsize_t>(T); t0 += chunk[0]) {
    const hsize_t off[4] = {t0, 0, 0, 0};
    hsize_t stored = 0;
    if (H5Dget_chunk_storage_size(ds.get(), off, &stored) < 0 || stored == 0) return false;
    raw.resize(static_cast<size_t>(stored));
    uint32_t mask = 0;
    if (H5Dread_chunk(ds.get(), H5P_DEFAULT, off, &mask, raw.data()) < 0) return false;
    const size_t frames = std::min<size_t>(chunk[0], static_cast<size_t>(T) - t0);
    const bool full = frames == chunk[0];
    uint8_t* dst = out.data() + static_cast<size_t>(t0) * frame;
    if (!full) edge.resize(chunk_bytes);
    uint8_t* into = full ? dst : edge.data();
    if (nf == 0 || (mask & 1u)) {  // stored unfiltered
      if (raw.size() != chunk_bytes) return false;
      std::memcpy(into, raw.data(), chunk_bytes);
    } else if (!inflate(raw.data(), raw.size(), into, chunk_bytes)) {
      return false;
    }
    if (!full) std::memcpy(dst, edge.data(), frames * frame);
  }
  return true;
}

FlowSourceReader::FlowSourceReader(const std::string& path, const FlowSettings& s)
    : impl_(std::make_unique<Impl>(path)) {
  if (s.estimator == "oracle") impl_->fields |= data::kGtFlow;
  if (parse_mask_spec(s.mask, s.min_area).kind == MaskSpec::Kind::kGroundTruth)
    impl_->fields |= data::kGtMask;
  impl_->want_render = s.scale != 1 && s.estimator != "oracle";
}

FlowSourceReader::~FlowSourceReader() = default;

data::Trajectory FlowSourceReader::read(const std::string& group,
                                        std::vector<uint8_t> recycled) const {
  // Every field but obs_render through laof_data (which also checks obs_render's type and
  // shape and sets render_size), then obs_render by direct chunk reads when it can.
  data::Trajectory t = impl_->reader.read(group, impl_->fields);
  if (!impl_->want_render || t.render_size == 0) return t;
  t.obs_render = std::move(recycled);
  if (impl_->read_render_direct(group, t.T, t.render_size, t.obs_render)) return t;
  // Any other layout, a missing or corrupt chunk: laof_data reads it (and names the error).
  return impl_->reader.read(group, impl_->fields | data::kObsRender);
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
  data::h5::quiet();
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
    if (!src.valid()) fail(path, "cannot open as HDF5");
    H dst(H5Fcreate(tmp.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, fapl.get()), H5Fclose);
    if (!dst.valid()) fail(tmp, "cannot create");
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
    Deflater deflate(kGzipLevel);
    for (size_t i = 0; i < srcinfo.groups.size(); ++i) {
      const std::string& g = srcinfo.groups[i];
      const std::string where = path + ": group '" + g + "'";
      H sg(H5Gopen2(src.get(), g.c_str(), H5P_DEFAULT), H5Gclose);
      if (!sg.valid()) fail(where, "cannot open group");
      H dg(H5Gcreate2(dst.get(), g.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
      if (!dg.valid()) fail(tmp, "cannot create group '" + g + "'");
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
      write_dataset(dg.get(), "obs_of", u8.get(), d, f.obs_of.data(), where, &deflate);
      write_dataset(dg.get(), "obs_sam", u8.get(), d, f.obs_sam.data(), where, &deflate);
      write_dataset(dg.get(), "mask_nums", i8.get(), {d[0]}, f.mask_nums.data(), where);
    }
    std::set<std::string> skip;
    for (const auto& [k, v] : attrs) skip.insert(k);
    copy_attributes(src.get(), dst.get(), skip, path);
    for (const auto& [k, v] : attrs) write_string_attr(dst.get(), k, v, tmp);
    src.close();
    if (dst.close() < 0) fail(tmp, "closing the file failed");
    io::publish_file(tmp, path);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
}

}  // namespace laof::flow
