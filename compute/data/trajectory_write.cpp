// Writing trajectory files atomically (trajectory_file.h).
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "data/h5.h"
#include "data/trajectory_file.h"
#include "io/atomic_file.h"

namespace laof::data {

using h5::Handle;
using h5::Where;

// ---------------------------------------------------------------- writer

struct TrajectoryFileWriter::Impl {
  Handle file;
  Handle bool_type;
};

namespace {

void write_dataset(hid_t group, const Where& w, const std::string& name, hid_t file_type,
                   hid_t mem_type, const std::vector<hsize_t>& dims, const void* data,
                   const WriteOptions& opts) {
  const Where at{w.file, w.group, name};
  Handle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
  if (!space.valid()) h5::fail(at, "H5Screate_simple failed (" + h5::last_error() + ")");
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  if (!dcpl.valid()) h5::fail(at, "H5Pcreate failed (" + h5::last_error() + ")");
  // Chunks: whole rows of the trailing dimensions, about 64 KiB, at most 8 frames for images.
  std::vector<hsize_t> chunk = dims;
  const size_t elem = H5Tget_size(file_type);
  hsize_t row = elem;
  for (size_t i = 1; i < dims.size(); ++i) row *= dims[i];
  const hsize_t max_rows = dims.size() > 2 ? 8 : 16384;
  chunk[0] = std::clamp<hsize_t>((64 * 1024) / std::max<hsize_t>(row, 1), 1, max_rows);
  chunk[0] = std::min(chunk[0], dims[0]);
  h5::check(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), at,
            "H5Pset_chunk");
  if (opts.shuffle && elem > 1) h5::check(H5Pset_shuffle(dcpl.get()), at, "H5Pset_shuffle");
  if (opts.gzip_level > 0)
    h5::check(H5Pset_deflate(dcpl.get(), static_cast<unsigned>(std::min(opts.gzip_level, 9))), at,
              "H5Pset_deflate");
  Handle ds(
      H5Dcreate2(group, name.c_str(), file_type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
      H5Dclose);
  if (!ds.valid()) h5::fail(at, "cannot create the dataset (" + h5::last_error() + ")");
  if (H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    h5::fail(at, "cannot write the data (" + h5::last_error() + ")");
  h5::check(ds.close(), at, "closing the dataset");
}

}  // namespace

TrajectoryFileWriter::TrajectoryFileWriter(std::string path, WriteOptions opts)
    : impl_(std::make_unique<Impl>()), path_(std::move(path)), opts_(opts) {
  h5::quiet();
  tmp_ = io::temp_path_for(path_);
  impl_->file = h5::file_create(tmp_);
  // h5py's bool: enum {FALSE = 0, TRUE = 1} over a signed 8-bit integer.
  impl_->bool_type = Handle(H5Tenum_create(H5T_NATIVE_INT8), H5Tclose);
  const Where w{tmp_, "", "done"};
  if (!impl_->bool_type.valid()) h5::fail(w, "H5Tenum_create failed (" + h5::last_error() + ")");
  const int8_t f = 0, t = 1;
  h5::check(H5Tenum_insert(impl_->bool_type.get(), "FALSE", &f), w, "H5Tenum_insert");
  h5::check(H5Tenum_insert(impl_->bool_type.get(), "TRUE", &t), w, "H5Tenum_insert");
}

TrajectoryFileWriter::~TrajectoryFileWriter() {
  if (committed_) return;
  impl_->file.reset();
  std::error_code ec;
  std::filesystem::remove(tmp_, ec);
}

std::string TrajectoryFileWriter::add(const Trajectory& t) {
  std::string name = "demo" + std::to_string(count_ + 1);
  add(name, t);
  return name;
}

void TrajectoryFileWriter::add(const std::string& group, const Trajectory& t) {
  h5::quiet();
  if (committed_) throw std::logic_error(path_ + ": add() after commit()");
  validate(t, path_ + ": group '" + group + "'");
  const Where w{path_, group, ""};
  Handle g = h5::group_create(impl_->file.get(), group, w);
  const auto T = static_cast<hsize_t>(t.T), H = static_cast<hsize_t>(t.H),
             W = static_cast<hsize_t>(t.W);
  write_dataset(g.get(), w, "obs", H5T_STD_U8LE, H5T_NATIVE_UINT8, {T, H, W, 3}, t.obs.data(),
                opts_);
  if (!t.ta.empty())
    write_dataset(g.get(), w, "ta", H5T_STD_I64LE, H5T_NATIVE_INT64, {T}, t.ta.data(), opts_);
  if (!t.actions.empty())
    write_dataset(g.get(), w, "actions", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT,
                  {T, static_cast<hsize_t>(t.action_dim)}, t.actions.data(), opts_);
  write_dataset(g.get(), w, "done", impl_->bool_type.get(), impl_->bool_type.get(), {T},
                t.done.data(), opts_);
  write_dataset(g.get(), w, "rewards", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {T}, t.rewards.data(),
                opts_);
  std::vector<float> ep = t.ep_returns;
  if (ep.empty()) {
    float sum = 0;
    for (float r : t.rewards) sum += r;
    ep.assign(T, sum);
  }
  write_dataset(g.get(), w, "ep_returns", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {T}, ep.data(), opts_);
  if (!t.obs_of.empty())
    write_dataset(g.get(), w, "obs_of", H5T_STD_U8LE, H5T_NATIVE_UINT8, {T, H, W, 3},
                  t.obs_of.data(), opts_);
  if (!t.obs_sam.empty())
    write_dataset(g.get(), w, "obs_sam", H5T_STD_U8LE, H5T_NATIVE_UINT8, {T, H, W, 3},
                  t.obs_sam.data(), opts_);
  if (!t.mask_nums.empty())
    write_dataset(g.get(), w, "mask_nums", H5T_STD_I8LE, H5T_NATIVE_INT8, {T}, t.mask_nums.data(),
                  opts_);
  if (!t.gt_mask.empty())
    write_dataset(g.get(), w, "gt_mask", H5T_STD_U8LE, H5T_NATIVE_UINT8, {T, H, W},
                  t.gt_mask.data(), opts_);
  if (!t.gt_flow.empty())
    write_dataset(g.get(), w, "gt_flow", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {T, H, W, 2},
                  t.gt_flow.data(), opts_);
  if (!t.obs_render.empty()) {
    const auto R = static_cast<hsize_t>(t.render_size);
    write_dataset(g.get(), w, "obs_render", H5T_STD_U8LE, H5T_NATIVE_UINT8, {T, R, R, 3},
                  t.obs_render.data(), opts_);
  }
  if (!t.instruction.empty()) h5::write_string_attribute(g.get(), "instruction", t.instruction, w);
  for (const auto& [k, v] : t.attributes) h5::write_string_attribute(g.get(), k, v, w);
  h5::check(g.close(), w, "closing the group");
  ++count_;
}

void TrajectoryFileWriter::commit(const Attributes& attrs) {
  h5::quiet();
  if (committed_) throw std::logic_error(path_ + ": commit() twice");
  const Where w{path_, "", ""};
  for (const auto& [k, v] : attrs) h5::write_string_attribute(impl_->file.get(), k, v, w);
  h5::check(H5Fflush(impl_->file.get(), H5F_SCOPE_GLOBAL), w, "flushing");
  h5::check(impl_->file.close(), w, "closing");
  io::publish_file(tmp_, path_);
  committed_ = true;
}

void write_trajectory_file(const std::string& path, const Attributes& attrs,
                           const std::vector<Trajectory>& trajectories, WriteOptions opts) {
  TrajectoryFileWriter w(path, opts);
  for (const Trajectory& t : trajectories) w.add(t);
  w.commit(attrs);
}

}  // namespace laof::data
