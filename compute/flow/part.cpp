#include "flow/part.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "io/atomic_file.h"

namespace laof::flow {
namespace {

constexpr char kMagic[8] = {'L', 'A', 'O', 'F', 'P', 'A', 'R', 'T'};
constexpr uint32_t kFormat = 1;

constexpr uint64_t kFnvBasis = 0xcbf29ce484222325ull;

uint64_t fnv1a(std::string_view s, uint64_t h = kFnvBasis) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

// Where encode() puts the bytes: piece by piece, with the running checksum.
class Sink {
 public:
  virtual ~Sink() = default;
  void put(const void* p, size_t n) {
    const std::string_view v(static_cast<const char*>(p), n);
    h_ = fnv1a(v, h_);
    write(v);
  }
  void put_u32(uint32_t v) { put(&v, 4); }
  void put_str(const std::string& s) {
    put_u32(static_cast<uint32_t>(s.size()));
    put(s.data(), s.size());
  }
  void finish() {  // the checksum of everything before it
    const uint64_t h = h_;
    write(std::string_view(reinterpret_cast<const char*>(&h), 8));
  }

 protected:
  virtual void write(std::string_view v) = 0;

 private:
  uint64_t h_ = kFnvBasis;
};

class StringSink final : public Sink {
 public:
  explicit StringSink(std::string& out) : out_(out) {}

 private:
  void write(std::string_view v) override { out_.append(v); }
  std::string& out_;
};

// Buffered writes to a file descriptor (no copy of the whole part in memory).
class FdSink final : public Sink {
 public:
  FdSink(int fd, const std::string& path) : fd_(fd), path_(path) { buf_.reserve(kBuf); }
  void flush() {
    size_t done = 0;
    while (done < buf_.size()) {
      const ssize_t w = ::write(fd_, buf_.data() + done, buf_.size() - done);
      if (w < 0) {
        if (errno == EINTR) continue;
        throw std::runtime_error(path_ + ": cannot write flow part: " + std::strerror(errno));
      }
      done += static_cast<size_t>(w);
    }
    buf_.clear();
  }

 private:
  static constexpr size_t kBuf = 1 << 16;
  void write(std::string_view v) override {
    while (!v.empty()) {
      const size_t n = std::min(v.size(), kBuf - buf_.size());
      buf_.append(v.substr(0, n));
      v.remove_prefix(n);
      if (buf_.size() == kBuf) flush();
    }
  }
  int fd_;
  const std::string& path_;
  std::string buf_;
};

void encode(const FlowPart& p, Sink& out) {
  const size_t n = static_cast<size_t>(p.end - p.begin);
  if (p.end < p.begin || p.groups.size() != n || p.flows.size() != n || p.T.size() != n ||
      p.H.size() != n || p.W.size() != n)
    throw std::invalid_argument("encode_part: inconsistent part");
  for (size_t i = 0; i < n; ++i) {
    const TrajectoryFlow& f = p.flows[i];
    const size_t frames = static_cast<size_t>(p.T[i]) * p.H[i] * p.W[i] * 3;
    if (f.obs_of.size() != frames || f.obs_sam.size() != frames ||
        f.mask_nums.size() != static_cast<size_t>(p.T[i]))
      throw std::invalid_argument("encode_part: flow of " + p.groups[i] + " has wrong sizes");
  }
  out.put(kMagic, 8);
  out.put_u32(kFormat);
  out.put_u32(static_cast<uint32_t>(p.attributes.size()));
  for (const auto& [k, v] : p.attributes) {
    out.put_str(k);
    out.put_str(v);
  }
  out.put_u32(static_cast<uint32_t>(p.begin));
  out.put_u32(static_cast<uint32_t>(p.end));
  for (size_t i = 0; i < n; ++i) {
    const TrajectoryFlow& f = p.flows[i];
    out.put_str(p.groups[i]);
    out.put_u32(static_cast<uint32_t>(p.T[i]));
    out.put_u32(static_cast<uint32_t>(p.H[i]));
    out.put_u32(static_cast<uint32_t>(p.W[i]));
    out.put(f.obs_of.data(), f.obs_of.size());
    out.put(f.obs_sam.data(), f.obs_sam.size());
    out.put(f.mask_nums.data(), f.mask_nums.size());
  }
  out.finish();
}

struct Cursor {
  std::string_view s;
  size_t pos = 0;
  const std::string& name;
  [[noreturn]] void bad(const std::string& why) const {
    throw std::runtime_error(name + ": flow part is corrupt: " + why);
  }
  std::string_view take(size_t n) {
    if (n > s.size() - pos) bad("truncated");
    const std::string_view v = s.substr(pos, n);
    pos += n;
    return v;
  }
  uint32_t u32() {
    uint32_t v;
    std::memcpy(&v, take(4).data(), 4);
    return v;
  }
  std::string str() { return std::string(take(u32())); }
};

}  // namespace

std::string encode_part(const FlowPart& p) {
  std::string out;
  StringSink sink(out);
  encode(p, sink);
  return out;
}

FlowPart decode_part(std::string_view bytes, const std::string& name) {
  Cursor c{bytes, 0, name};
  if (bytes.size() < 8 + 8 || std::memcmp(bytes.data(), kMagic, 8) != 0) c.bad("not a flow part");
  uint64_t stored;
  std::memcpy(&stored, bytes.data() + bytes.size() - 8, 8);
  if (fnv1a(bytes.substr(0, bytes.size() - 8)) != stored) c.bad("checksum mismatch");
  c.s = bytes.substr(0, bytes.size() - 8);
  c.take(8);
  if (c.u32() != kFormat) c.bad("unknown format version");
  FlowPart p;
  const uint32_t na = c.u32();
  for (uint32_t i = 0; i < na; ++i) {
    std::string k = c.str();
    p.attributes[k] = c.str();
  }
  p.begin = static_cast<int>(c.u32());
  p.end = static_cast<int>(c.u32());
  if (p.end < p.begin) c.bad("end < begin");
  for (int i = p.begin; i < p.end; ++i) {
    p.groups.push_back(c.str());
    const uint32_t T = c.u32(), H = c.u32(), W = c.u32();
    if (T == 0 || H == 0 || W == 0 || uint64_t{T} * H * W > (uint64_t{1} << 34)) c.bad("bad shape");
    const size_t frames = static_cast<size_t>(T) * H * W * 3;
    TrajectoryFlow f;
    const auto of = c.take(frames), sam = c.take(frames), nums = c.take(T);
    f.obs_of.assign(of.begin(), of.end());
    f.obs_sam.assign(sam.begin(), sam.end());
    f.mask_nums.resize(T);
    std::memcpy(f.mask_nums.data(), nums.data(), T);
    p.T.push_back(static_cast<int>(T));
    p.H.push_back(static_cast<int>(H));
    p.W.push_back(static_cast<int>(W));
    p.flows.push_back(std::move(f));
  }
  if (c.pos != c.s.size()) c.bad("trailing bytes");
  return p;
}

void write_part_file(const std::string& path, const FlowPart& p) {
  std::error_code dir_ec;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path(), dir_ec);
  const std::string tmp = io::temp_path_for(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error(path + ": cannot create flow part: " + std::strerror(errno));
  try {
    FdSink sink(fd, path);
    encode(p, sink);
    sink.flush();
  } catch (...) {
    ::close(fd);
    ::unlink(tmp.c_str());
    throw;
  }
  if (::close(fd) != 0) {
    ::unlink(tmp.c_str());
    throw std::runtime_error(path + ": cannot write flow part");
  }
  io::publish_file(tmp, path);
}

FlowPart read_part_file(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error(path + ": cannot open flow part: " + std::strerror(errno));
  std::string bytes;
  struct stat st {};
  if (::fstat(fd, &st) == 0 && st.st_size > 0) bytes.reserve(static_cast<size_t>(st.st_size));
  char buf[1 << 16];
  for (;;) {
    const ssize_t r = ::read(fd, buf, sizeof buf);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) {
      const std::string err = std::strerror(errno);
      ::close(fd);
      throw std::runtime_error(path + ": cannot read flow part: " + err);
    }
    if (r == 0) break;
    bytes.append(buf, static_cast<size_t>(r));
  }
  ::close(fd);
  return decode_part(bytes, path);
}

}  // namespace laof::flow
