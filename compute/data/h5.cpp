#include "data/h5.h"

#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace laof::data::h5 {

void quiet() {
  thread_local bool done = false;
  if (done) return;
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  done = true;
}

namespace {

herr_t walk_cb(unsigned, const H5E_error2_t* err, void* data) {
  auto* out = static_cast<std::vector<std::string>*>(data);
  if (err != nullptr && err->desc != nullptr) out->emplace_back(err->desc);
  return 0;
}

}  // namespace

std::string last_error() {
  // Walking upward: the most specific message first, the API call's last.
  std::vector<std::string> msgs;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, walk_cb, &msgs);
  H5Eclear2(H5E_DEFAULT);
  if (msgs.empty()) return "no HDF5 message";
  if (msgs.size() == 1 || msgs.front() == msgs.back()) return msgs.front();
  return msgs.back() + ": " + msgs.front();
}

std::string Where::str() const {
  std::string s = file;
  if (!group.empty()) s += ": group '" + group + "'";
  if (!field.empty()) s += (group.empty() ? ": field '" : ", field '") + field + "'";
  return s;
}

void fail(const Where& w, const std::string& what) {
  throw std::runtime_error(w.str() + ": " + what);
}

Handle file_open_ro(const std::string& path) {
  quiet();
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (fapl.valid()) {
    // Our writers never expose a file while it is written (temporary name + rename), so
    // readers need no lock; locks also fail on some network file systems.
    H5Pset_file_locking(fapl.get(), false, true);
  }
  Handle f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.valid() ? fapl.get() : H5P_DEFAULT),
           H5Fclose);
  if (!f.valid()) fail({path, "", ""}, "cannot open as HDF5 (" + last_error() + ")");
  return f;
}

Handle file_create(const std::string& path) {
  quiet();
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (fapl.valid()) H5Pset_file_locking(fapl.get(), false, true);
  Handle f(
      H5Fcreate(path.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, fapl.valid() ? fapl.get() : H5P_DEFAULT),
      H5Fclose);
  if (!f.valid()) fail({path, "", ""}, "cannot create (" + last_error() + ")");
  return f;
}

Handle group_open(hid_t loc, const std::string& name, const Where& w) {
  Handle g(H5Gopen2(loc, name.c_str(), H5P_DEFAULT), H5Gclose);
  if (!g.valid()) fail(w, "cannot open group (" + last_error() + ")");
  return g;
}

Handle group_create(hid_t loc, const std::string& name, const Where& w) {
  Handle g(H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  if (!g.valid()) fail(w, "cannot create group (" + last_error() + ")");
  return g;
}

Handle dataset_open(hid_t loc, const std::string& name, const Where& w) {
  Handle d(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!d.valid()) fail(w, "cannot open dataset (" + last_error() + ")");
  return d;
}

Handle type_of(hid_t dataset, const Where& w) {
  Handle t(H5Dget_type(dataset), H5Tclose);
  if (!t.valid()) fail(w, "cannot read the datatype (" + last_error() + ")");
  return t;
}

Handle space_of(hid_t dataset, const Where& w) {
  Handle s(H5Dget_space(dataset), H5Sclose);
  if (!s.valid()) fail(w, "cannot read the dataspace (" + last_error() + ")");
  return s;
}

Handle attr_open(hid_t loc, const std::string& name, const Where& w) {
  Handle a(H5Aopen(loc, name.c_str(), H5P_DEFAULT), H5Aclose);
  if (!a.valid()) fail(w, "cannot open attribute '" + name + "' (" + last_error() + ")");
  return a;
}

bool has_dataset(hid_t loc, const std::string& name, const Where& w) {
  const htri_t e = H5Lexists(loc, name.c_str(), H5P_DEFAULT);
  if (e < 0) fail(w, "cannot look the field up (" + last_error() + ")");
  if (e == 0) return false;
  H5O_info_t info;
  if (H5Oget_info_by_name2(loc, name.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0)
    fail(w, "cannot inspect the object (" + last_error() + ")");
  if (info.type != H5O_TYPE_DATASET) fail(w, "is not a dataset");
  return true;
}

std::vector<int64_t> dims_of(hid_t dataset, const Where& w) {
  Handle sp = space_of(dataset, w);
  const H5S_class_t cls = H5Sget_simple_extent_type(sp.get());
  if (cls == H5S_SCALAR) return {};
  if (cls != H5S_SIMPLE) fail(w, "has no simple dataspace");
  const int nd = H5Sget_simple_extent_ndims(sp.get());
  if (nd < 0 || nd > 8) fail(w, "has an unreadable rank (" + last_error() + ")");
  hsize_t d[8] = {};
  if (H5Sget_simple_extent_dims(sp.get(), d, nullptr) < 0)
    fail(w, "has unreadable dimensions (" + last_error() + ")");
  std::vector<int64_t> out(static_cast<size_t>(nd));
  for (int i = 0; i < nd; ++i) {
    if (d[i] > (1ull << 40)) fail(w, "has an absurd dimension " + std::to_string(d[i]));
    out[static_cast<size_t>(i)] = static_cast<int64_t>(d[i]);
  }
  return out;
}

std::string describe_type(hid_t type) {
  const H5T_class_t cls = H5Tget_class(type);
  const size_t size = H5Tget_size(type);
  switch (cls) {
    case H5T_INTEGER: {
      const bool sign = H5Tget_sign(type) == H5T_SGN_2;
      return std::string(sign ? "int" : "uint") + std::to_string(8 * size);
    }
    case H5T_FLOAT:
      return "float" + std::to_string(8 * size);
    case H5T_ENUM: {
      Handle base(H5Tget_super(type), H5Tclose);
      const int n = H5Tget_nmembers(type);
      std::string s = "enum(" + (base.valid() ? describe_type(base.get()) : std::string("?"));
      for (int i = 0; i < n && i < 4; ++i) {
        char* name = H5Tget_member_name(type, static_cast<unsigned>(i));
        if (name != nullptr) {
          s += std::string(i ? "," : ":") + name;
          H5free_memory(name);
        }
      }
      return s + ")";
    }
    case H5T_STRING:
      return "string";
    case H5T_COMPOUND:
      return "compound";
    case H5T_ARRAY:
      return "array";
    default:
      return "type class " + std::to_string(static_cast<int>(cls));
  }
}

namespace {

struct ChildList {
  hid_t loc;
  H5O_type_t want;
  std::vector<std::string> names;
  bool failed = false;
};

herr_t child_cb(hid_t group, const char* name, const H5L_info_t* info, void* data) {
  auto* c = static_cast<ChildList*>(data);
  if (info == nullptr || info->type != H5L_TYPE_HARD) return 0;
  H5O_info_t oi;
  if (H5Oget_info_by_name2(group, name, &oi, H5O_INFO_BASIC, H5P_DEFAULT) < 0) {
    c->failed = true;
    return -1;
  }
  if (oi.type == c->want) c->names.emplace_back(name);
  return 0;
}

std::vector<std::string> children(hid_t loc, H5O_type_t want, const Where& w) {
  ChildList c{loc, want, {}, false};
  hsize_t idx = 0;
  if (H5Literate(loc, H5_INDEX_NAME, H5_ITER_INC, &idx, child_cb, &c) < 0 || c.failed)
    fail(w, "cannot list the members (" + last_error() + ")");
  return c.names;
}

}  // namespace

std::vector<std::string> child_groups(hid_t loc, const Where& w) {
  return children(loc, H5O_TYPE_GROUP, w);
}

std::vector<std::string> child_datasets(hid_t loc, const Where& w) {
  return children(loc, H5O_TYPE_DATASET, w);
}

namespace {

struct AttrList {
  std::vector<std::pair<std::string, std::string>> out;
  std::string error;
};

std::string attr_text(hid_t attr, bool& ok) {
  ok = false;
  Handle type(H5Aget_type(attr), H5Tclose);
  Handle space(H5Aget_space(attr), H5Sclose);
  if (!type.valid() || !space.valid()) return {};
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n != 1) return {};
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls == H5T_STRING) {
    if (H5Tis_variable_str(type.get()) > 0) {
      Handle mem(H5Tcopy(H5T_C_S1), H5Tclose);
      H5Tset_size(mem.get(), H5T_VARIABLE);
      H5Tset_cset(mem.get(), H5Tget_cset(type.get()));
      char* p = nullptr;
      if (H5Aread(attr, mem.get(), &p) < 0) return {};
      std::string s = p != nullptr ? p : "";
      if (p != nullptr) H5free_memory(p);
      ok = true;
      return s;
    }
    const size_t size = H5Tget_size(type.get());
    if (size == 0 || size > (1u << 24)) return {};
    std::vector<char> buf(size + 1, '\0');
    Handle mem(H5Tcopy(type.get()), H5Tclose);
    if (H5Aread(attr, mem.get(), buf.data()) < 0) return {};
    ok = true;
    return std::string(buf.data(), strnlen(buf.data(), size));
  }
  if (cls == H5T_INTEGER) {
    const bool sign = H5Tget_sign(type.get()) == H5T_SGN_2;
    if (sign) {
      long long v = 0;
      if (H5Aread(attr, H5T_NATIVE_LLONG, &v) < 0) return {};
      ok = true;
      return std::to_string(v);
    }
    unsigned long long v = 0;
    if (H5Aread(attr, H5T_NATIVE_ULLONG, &v) < 0) return {};
    ok = true;
    return std::to_string(v);
  }
  if (cls == H5T_FLOAT) {
    double v = 0;
    if (H5Aread(attr, H5T_NATIVE_DOUBLE, &v) < 0) return {};
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    ok = true;
    return buf;
  }
  return {};
}

herr_t attr_cb(hid_t loc, const char* name, const H5A_info_t*, void* data) {
  auto* l = static_cast<AttrList*>(data);
  Handle a(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose);
  if (!a.valid()) {
    l->error = std::string("cannot open attribute '") + name + "'";
    return -1;
  }
  bool ok = false;
  std::string v = attr_text(a.get(), ok);
  if (ok) l->out.emplace_back(name, std::move(v));
  H5Eclear2(H5E_DEFAULT);
  return 0;
}

}  // namespace

std::vector<std::pair<std::string, std::string>> read_attributes(hid_t loc, const Where& w) {
  AttrList l;
  hsize_t idx = 0;
  if (H5Aiterate2(loc, H5_INDEX_NAME, H5_ITER_INC, &idx, attr_cb, &l) < 0)
    fail(w, (l.error.empty() ? std::string("cannot list the attributes") : l.error) + " (" +
                last_error() + ")");
  return l.out;
}

void write_string_attribute(hid_t loc, const std::string& name, const std::string& value,
                            const Where& w) {
  const htri_t e = H5Aexists(loc, name.c_str());
  if (e < 0) fail(w, "cannot look attribute '" + name + "' up (" + last_error() + ")");
  if (e > 0) check(H5Adelete(loc, name.c_str()), w, ("deleting attribute " + name).c_str());
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  if (!type.valid()) fail(w, "H5Tcopy failed (" + last_error() + ")");
  check(H5Tset_size(type.get(), H5T_VARIABLE), w, "H5Tset_size");
  check(H5Tset_cset(type.get(), H5T_CSET_UTF8), w, "H5Tset_cset");
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  if (!space.valid()) fail(w, "H5Screate failed (" + last_error() + ")");
  Handle a(H5Acreate2(loc, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
           H5Aclose);
  if (!a.valid()) fail(w, "cannot create attribute '" + name + "' (" + last_error() + ")");
  const char* p = value.c_str();
  check(H5Awrite(a.get(), type.get(), &p), w, ("writing attribute " + name).c_str());
}

}  // namespace laof::data::h5
