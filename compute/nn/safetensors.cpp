#include "nn/safetensors.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <filesystem>
#include <limits>
#include <set>
#include <string>
#include <system_error>

#include "io/atomic_file.h"
#include "io/json.h"
#include "nn/safetensors_header.h"

namespace laof::nn {

static_assert(std::endian::native == std::endian::little,
              "safetensors data is little-endian; big-endian hosts would need byte swapping");

using namespace safetensors_detail;  // the header's helpers and parser (safetensors_header.h)

namespace {

std::string errno_text(int err) {
  return std::error_code(err, std::generic_category()).message();
}

// ---------------------------------------------------------------------------------------------
// Writing

// Validates f and returns the padded JSON header (its length is a multiple of 8): compact, the
// metadata first (in key order), then the tensors in file order.
std::string build_header(const SafetensorsFile& f, const std::string& file) {
  io::Json h = io::Json::object();
  if (!f.metadata.empty()) {
    io::Json md = io::Json::object();
    for (const auto& [k, v] : f.metadata) {
      if (!valid_utf8(k)) fail(file, "metadata key " + quote_name(k) + " is not valid UTF-8");
      if (!valid_utf8(v)) fail(file, "metadata value of " + quote_name(k) + " is not valid UTF-8");
      md[k] = v;
    }
    h[kMetadataKey] = std::move(md);
  }
  std::set<std::string_view> names;
  uint64_t offset = 0;
  for (const NamedTensor& t : f.tensors) {
    const std::string name = "tensor " + quote_name(t.name);
    if (t.name.empty()) fail(file, "a tensor has an empty name");
    if (t.name == kMetadataKey) fail(file, "a tensor may not be named __metadata__");
    if (!valid_utf8(t.name)) fail(file, name + ": name is not valid UTF-8");
    if (!names.insert(t.name).second) fail(file, "duplicate " + name);
    const size_t esize = dtype_size(t.dtype);
    if (esize == 0) fail(file, name + ": unsupported dtype " + quote_name(t.dtype));
    int64_t n = 0;
    try {
      n = safetensors_detail::checked_numel(t.shape);
    } catch (const std::exception& e) {
      fail(file, name + ": " + e.what());
    }
    uint64_t need = 0;
    const bool overflow = __builtin_mul_overflow(static_cast<uint64_t>(n), esize, &need);
    if (overflow || need != t.bytes.size()) {
      fail(file, name + " has " + std::to_string(t.bytes.size()) + " bytes but shape " +
                     shape_to_string(t.shape) + " of " + t.dtype + " needs " +
                     (overflow ? std::string("more than 2^64") : std::to_string(need)));
    }
    const uint64_t begin = offset;
    offset += t.bytes.size();
    h[t.name] = {{"dtype", t.dtype}, {"shape", t.shape}, {"data_offsets", {begin, offset}}};
  }
  std::string text = h.dump();
  text.append((8 - text.size() % 8) % 8, ' ');
  if (text.size() > kMaxHeaderBytes) fail(file, "header would exceed the 100 MiB limit");
  return text;
}

std::array<uint8_t, 8> le_u64(uint64_t v) {
  std::array<uint8_t, 8> b{};
  for (int i = 0; i < 8; ++i) b[static_cast<size_t>(i)] = static_cast<uint8_t>(v >> (8 * i));
  return b;
}

// RAII file descriptor.
struct Fd {
  int fd = -1;
  explicit Fd(int f) : fd(f) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

// Reads exactly n bytes at offset; throws on error or early end of file.
void pread_all(int fd, uint8_t* dst, uint64_t n, uint64_t offset, const std::string& file) {
  while (n > 0) {
    const size_t chunk = static_cast<size_t>(std::min<uint64_t>(n, uint64_t{1} << 30));
    const ssize_t r = ::pread(fd, dst, chunk, static_cast<off_t>(offset));
    if (r < 0) {
      if (errno == EINTR) continue;
      fail(file, "read failed: " + errno_text(errno));
    }
    if (r == 0) fail(file, "unexpected end of file (file shrank while reading?)");
    dst += r;
    n -= static_cast<uint64_t>(r);
    offset += static_cast<uint64_t>(r);
  }
}

void write_all(int fd, const uint8_t* src, size_t n, const std::string& what) {
  while (n > 0) {
    const size_t chunk = std::min<size_t>(n, size_t{1} << 30);
    const ssize_t r = ::write(fd, src, chunk);
    if (r < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(what + ": write failed: " + errno_text(errno));
    }
    src += r;
    n -= static_cast<size_t>(r);
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Public API

int64_t NamedTensor::numel() const {
  return safetensors_detail::checked_numel(shape);
}

const NamedTensor* SafetensorsFile::find(const std::string& name) const {
  for (const NamedTensor& t : tensors) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

const NamedTensor& SafetensorsFile::at(const std::string& name) const {
  if (const NamedTensor* t = find(name)) return *t;
  throw std::out_of_range("safetensors: no tensor named " + quote_name(name));
}

size_t dtype_size(std::string_view dtype) {
  if (dtype == "F32" || dtype == "I32") return 4;
  if (dtype == "F64" || dtype == "I64" || dtype == "U64") return 8;
  if (dtype == "U8") return 1;
  return 0;
}

std::string shape_to_string(std::span<const int64_t> shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += ',';
    s += std::to_string(shape[i]);
  }
  return s + "]";
}

namespace safetensors_detail {
int64_t checked_numel(std::span<const int64_t> shape) {
  bool zero = false;
  for (const int64_t d : shape) {
    if (d < 0) throw std::invalid_argument("negative dimension in shape " + shape_to_string(shape));
    if (d == 0) zero = true;
  }
  if (zero) return 0;
  int64_t n = 1;
  for (const int64_t d : shape) {
    if (n > std::numeric_limits<int64_t>::max() / d) {
      throw std::invalid_argument("shape " + shape_to_string(shape) + " has too many elements");
    }
    n *= d;
  }
  return n;
}

void check_tensor(const NamedTensor& t, const char* dtype, const std::vector<int64_t>& shape) {
  const std::string tn = "tensor " + quote_name(t.name);
  if (t.dtype != dtype) {
    throw std::runtime_error(tn + " has dtype " + quote_name(t.dtype) + ", expected " + dtype);
  }
  if (t.shape != shape) {
    throw std::runtime_error(tn + " has shape " + shape_to_string(t.shape) + ", expected " +
                             shape_to_string(shape));
  }
  const auto n = static_cast<uint64_t>(checked_numel(shape));
  if (t.bytes.size() != n * dtype_size(dtype)) {
    throw std::runtime_error(tn + " has " + std::to_string(t.bytes.size()) + " bytes, expected " +
                             std::to_string(n * dtype_size(dtype)));
  }
}
}  // namespace safetensors_detail

std::vector<uint8_t> encode_safetensors(const SafetensorsFile& f, const std::string& name) {
  const std::string header = build_header(f, name);
  size_t total = 8 + header.size();
  for (const NamedTensor& t : f.tensors) total += t.bytes.size();
  std::vector<uint8_t> out;
  out.reserve(total);
  const auto len = le_u64(header.size());
  out.insert(out.end(), len.begin(), len.end());
  out.insert(out.end(), header.begin(), header.end());
  for (const NamedTensor& t : f.tensors) out.insert(out.end(), t.bytes.begin(), t.bytes.end());
  return out;
}

SafetensorsFile decode_safetensors(std::span<const uint8_t> data, const std::string& name) {
  if (data.size() < 8) {
    fail(name, "too short for a safetensors file (" + std::to_string(data.size()) + " bytes)");
  }
  const uint64_t n = check_header_length(read_le_u64(data.data()), data.size(), name);
  const std::string_view text(reinterpret_cast<const char*>(data.data() + 8),
                              static_cast<size_t>(n));
  const uint64_t buffer_size = data.size() - 8 - n;
  Header h = parse_header(text, buffer_size, name);
  SafetensorsFile f;
  f.metadata = std::move(h.metadata);
  f.tensors.reserve(h.entries.size());
  const uint8_t* buffer = data.data() + 8 + n;
  for (Entry& e : h.entries) {
    NamedTensor t;
    t.name = std::move(e.name);
    t.dtype = std::move(e.dtype);
    t.shape = std::move(e.shape);
    t.bytes.assign(buffer + e.begin, buffer + e.end);
    f.tensors.push_back(std::move(t));
  }
  return f;
}

namespace {
// Opens `path` and reads and validates its header (every check of read_safetensors); *n gets
// the header length.
Header open_and_read_header(const std::string& path, Fd& fd, uint64_t* n_out) {
  // O_NONBLOCK so that opening a FIFO cannot hang; it has no effect on regular files.
  fd.fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd.fd < 0) fail(path, "cannot open: " + errno_text(errno));
  struct stat st {};
  if (::fstat(fd.fd, &st) != 0) fail(path, "cannot stat: " + errno_text(errno));
  if (!S_ISREG(st.st_mode)) fail(path, "not a regular file");
  const auto total = static_cast<uint64_t>(st.st_size);
  if (total < 8) {
    fail(path, "too short for a safetensors file (" + std::to_string(total) + " bytes)");
  }
  uint8_t len[8];
  pread_all(fd.fd, len, 8, 0, path);
  const uint64_t n = check_header_length(read_le_u64(len), total, path);
  std::string text(static_cast<size_t>(n), '\0');
  pread_all(fd.fd, reinterpret_cast<uint8_t*>(text.data()), n, 8, path);
  const uint64_t buffer_size = total - 8 - n;
  *n_out = n;
  return parse_header(text, buffer_size, path);
}
}  // namespace

std::map<std::string, std::string> read_safetensors_metadata(const std::string& path) {
  Fd fd(-1);
  uint64_t n = 0;
  return open_and_read_header(path, fd, &n).metadata;
}

SafetensorsFile read_safetensors(const std::string& path) {
  Fd fd(-1);
  uint64_t n = 0;
  Header h = open_and_read_header(path, fd, &n);
  // All sizes are now known to lie within the file, so the allocations below are bounded by it.
  SafetensorsFile f;
  f.metadata = std::move(h.metadata);
  f.tensors.reserve(h.entries.size());
  for (Entry& e : h.entries) {
    NamedTensor t;
    t.name = std::move(e.name);
    t.dtype = std::move(e.dtype);
    t.shape = std::move(e.shape);
    t.bytes.resize(static_cast<size_t>(e.end - e.begin));
    pread_all(fd.fd, t.bytes.data(), t.bytes.size(), 8 + n + e.begin, path);
    f.tensors.push_back(std::move(t));
  }
  return f;
}

void write_safetensors(const std::string& path, const SafetensorsFile& f) {
  const std::string header = build_header(f, path);  // validates before touching the disk
  const std::string tmp = io::temp_path_for(path);
  int raw = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (raw < 0) fail(path, "cannot create temporary file " + tmp + ": " + errno_text(errno));
  try {
    Fd fd(raw);
    raw = -1;
    const auto len = le_u64(header.size());
    write_all(fd.fd, len.data(), len.size(), path);
    write_all(fd.fd, reinterpret_cast<const uint8_t*>(header.data()), header.size(), path);
    for (const NamedTensor& t : f.tensors) write_all(fd.fd, t.bytes.data(), t.bytes.size(), path);
    const int c = ::close(fd.fd);
    fd.fd = -1;
    if (c != 0) fail(path, "close failed: " + errno_text(errno));
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
  io::publish_file(tmp, path);  // fsync, rename over `path`, fsync of the directory
}

}  // namespace laof::nn
