#include "io/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace laof::io {
namespace {

[[noreturn]] void fail(const std::string& target, const std::string& what, int err) {
  throw std::runtime_error(target + ": " + what + ": " + std::strerror(err));
}

// fsync of `path` opened with `flags`; returns 0 or the errno of the failing call, and never
// leaks the descriptor.
int sync_path(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) return errno;
  int err = 0;
  if (::fsync(fd) != 0) err = errno;
  if (::close(fd) != 0 && err == 0) err = errno;
  return err;
}

}  // namespace

std::string temp_path_for(const std::string& target) {
  static std::atomic<unsigned long> counter{0};
  const std::filesystem::path p(target);
  const std::string name = "." + p.filename().string() + ".tmp." + std::to_string(::getpid()) +
                           "." + std::to_string(counter++);
  return (p.parent_path() / name).string();
}

void publish_file(const std::string& tmp, const std::string& target) {
  if (const int err = sync_path(tmp, O_RDONLY); err != 0) {
    ::unlink(tmp.c_str());
    fail(target, "cannot fsync the temporary file " + tmp, err);
  }
  if (std::rename(tmp.c_str(), target.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    fail(target, "cannot rename " + tmp + " over it", err);
  }
  const std::string dir = std::filesystem::path(target).parent_path().string();
  // EINVAL: a file system without directory fsync (the rename is done and ordered anyway).
  if (const int err = sync_path(dir.empty() ? "." : dir, O_RDONLY | O_DIRECTORY);
      err != 0 && err != EINVAL)
    fail(target, "written, but fsync of its directory failed", err);
}

void write_file_atomic(const std::string& target, std::string_view content) {
  const std::string tmp = temp_path_for(target);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) fail(target, "cannot create the temporary file " + tmp, errno);
  size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      fail(target, "cannot write " + tmp, err);
    }
    done += static_cast<size_t>(n);
  }
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    fail(target, "cannot write " + tmp, err);
  }
  publish_file(tmp, target);
}

}  // namespace laof::io
