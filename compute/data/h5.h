#pragma once
// The project's one owner of HDF5 handles, with checked calls: used by laof_data and by
// laof_flow's HDF5 adapter (flow/flow_file.cpp); nothing outside the compute libraries.
//
// The HDF5 library's automatic error printing is switched off on every thread that enters
// laof_data (quiet()); failures become std::runtime_error whose message names the file, the
// group and the field, plus the innermost message of HDF5's error stack.
#include <hdf5.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace laof::data::h5 {

// Switches off HDF5's error printing for the calling thread (idempotent, cheap).
void quiet();

// The innermost description on the HDF5 error stack of this thread, then clears the stack.
std::string last_error();

// Where an operation happens, for error messages: "<file>: group '<g>', field '<f>'".
struct Where {
  std::string file, group, field;
  std::string str() const;
};
[[noreturn]] void fail(const Where& w, const std::string& what);
// fail() with HDF5's last error appended when the call returned a negative value.
inline void check(long long rc, const Where& w, const char* what) {
  if (rc < 0) fail(w, std::string(what) + " failed (" + last_error() + ")");
}

// One owner per kind of handle.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer c) : id_(id), close_(c) {}
  ~Handle() { reset(); }
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)), close_(o.close_) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
      close_ = o.close_;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset() {
    if (id_ >= 0 && close_ != nullptr) close_(id_);
    id_ = H5I_INVALID_HID;
  }
  // Closes now and reports failure (files: the last chance to see a write error).
  herr_t close() {
    herr_t rc = 0;
    if (id_ >= 0 && close_ != nullptr) rc = close_(id_);
    id_ = H5I_INVALID_HID;
    return rc;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer close_ = nullptr;
};

// Checked constructors: fail(w, what) when the id is negative.
Handle file_open_ro(const std::string& path);
Handle file_create(const std::string& path);
Handle group_open(hid_t loc, const std::string& name, const Where& w);
Handle group_create(hid_t loc, const std::string& name, const Where& w);
Handle dataset_open(hid_t loc, const std::string& name, const Where& w);
Handle type_of(hid_t dataset, const Where& w);
Handle space_of(hid_t dataset, const Where& w);
Handle attr_open(hid_t loc, const std::string& name, const Where& w);

// Whether `name` exists under loc and is a dataset (false when absent; throws if the lookup
// itself fails, e.g. corrupt metadata).
bool has_dataset(hid_t loc, const std::string& name, const Where& w);
// The dimensions of a dataset (fails unless simple).
std::vector<int64_t> dims_of(hid_t dataset, const Where& w);
// "uint8", "int64", "float32", "bool(enum int8)", "string", ... for messages and `info`.
std::string describe_type(hid_t type);

// Names of the direct children of a group that are groups / datasets, in name order.
std::vector<std::string> child_groups(hid_t loc, const Where& w);
std::vector<std::string> child_datasets(hid_t loc, const Where& w);

// Scalar string attributes (fixed or variable length); integer / float scalars are
// converted to decimal text; other attributes are skipped.
std::vector<std::pair<std::string, std::string>> read_attributes(hid_t loc, const Where& w);
// Writes a scalar variable-length UTF-8 string attribute (replacing one of the same name).
void write_string_attribute(hid_t loc, const std::string& name, const std::string& value,
                            const Where& w);

}  // namespace laof::data::h5
