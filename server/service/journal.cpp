#include "service/journal.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace laof::service {
namespace {

std::runtime_error sys_error(const std::string& what, const std::string& path) {
  return std::runtime_error(what + " '" + path + "': " + std::strerror(errno));
}

// Splits off the first n space-separated fields; the remainder (possibly with spaces) last.
std::vector<std::string> fields(const std::string& line, size_t n) {
  std::vector<std::string> out;
  size_t pos = 0;
  while (out.size() < n && pos <= line.size()) {
    const size_t sp = line.find(' ', pos);
    if (sp == std::string::npos) {
      out.push_back(line.substr(pos));
      pos = line.size() + 1;
      break;
    }
    out.push_back(line.substr(pos, sp - pos));
    pos = sp + 1;
  }
  if (pos <= line.size()) out.push_back(line.substr(pos));
  return out;
}

bool to_i64(const std::string& s, int64_t& v) {
  try {
    size_t used = 0;
    v = std::stoll(s, &used);
    return used == s.size();
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

JournalState replay_journal(const std::string& text) {
  JournalState st;
  size_t pos = 0;
  while (pos < text.size()) {
    const size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) {  // torn last record
      st.skipped.push_back(text.substr(pos));
      break;
    }
    const std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    if (line.empty()) continue;
    const auto f = fields(line, 1);
    const std::string& rec = f[0];
    bool ok = false;
    if (rec == "submitted") {
      const auto g = fields(line, 3);
      ok = g.size() == 4 && to_i64(g[1], st.seq) && to_i64(g[2], st.submitted_ms);
      if (ok) st.request_id = g[3];
    } else if (rec == "state") {
      const auto g = fields(line, 2);
      ok = g.size() >= 2 && (g[1] == "queued" || g[1] == "running" || g[1] == "done" ||
                             g[1] == "failed" || g[1] == "cancelled");
      if (ok) {
        st.state = g[1];
        st.message = g.size() > 2 ? g[2] : "";
      }
    } else if (rec == "task") {
      const auto g = fields(line, 3);
      int64_t idx = 0;
      ok = g.size() >= 3 && to_i64(g[2], idx);
      if (ok) st.tasks_done.insert({g[1], idx});
    } else if (rec == "checkpoint" || rec == "policy_checkpoint") {
      const auto g = fields(line, 2);
      int64_t step = 0;
      ok = g.size() == 3 && to_i64(g[1], step) && step > 0 && !g[2].empty();
      if (ok) {
        (rec == "checkpoint" ? st.checkpoint_step : st.policy_checkpoint_step) = step;
        (rec == "checkpoint" ? st.checkpoint_file : st.policy_checkpoint_file) = g[2];
      }
    } else if (rec == "result") {
      const auto g = fields(line, 4);
      int64_t steps = 0;
      ok = g.size() == 5 && to_i64(g[1], steps) && (g[3].size() == 64 || g[3] == "-");
      if (ok) {
        try {
          st.result_loss = std::stof(g[2]);
        } catch (const std::exception&) {
          ok = false;
        }
      }
      if (ok) {
        st.has_result = true;
        st.result_steps = steps;
        st.result_sha = g[3] == "-" ? "" : g[3];
        st.result_file = g[4];
      }
    }
    if (!ok) st.skipped.push_back(line);
  }
  return st;
}

JournalState replay_journal_file(const std::string& path) {
  return replay_journal(read_file(path));
}

Journal::Journal(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) throw sys_error("cannot open journal", path);
}
Journal::Journal(Journal&& o) noexcept : fd_(std::exchange(o.fd_, -1)), path_(std::move(o.path_)) {}
Journal& Journal::operator=(Journal&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(o.fd_, -1);
    path_ = std::move(o.path_);
  }
  return *this;
}
Journal::~Journal() {
  if (fd_ >= 0) ::close(fd_);
}

void Journal::append(const std::string& record) {
  if (fd_ < 0) throw std::logic_error("journal is not open");
  if (record.find('\n') != std::string::npos)
    throw std::invalid_argument("journal record contains a newline");
  const std::string line = record + "\n";
  size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw sys_error("cannot append to journal", path_);
    }
    done += static_cast<size_t>(n);
  }
  if (::fdatasync(fd_) != 0) throw sys_error("fdatasync failed on journal", path_);
}

void write_file_atomic(const std::string& path, const std::string& content) {
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw sys_error("cannot create", tmp);
  size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      ::close(fd);
      throw sys_error("cannot write", tmp);
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) throw sys_error("cannot sync", tmp);
  if (::rename(tmp.c_str(), path.c_str()) != 0) throw sys_error("cannot rename to", path);
  const std::string dir = std::filesystem::path(path).parent_path().string();
  const int dfd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void make_dirs(const std::string& path) {
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec) throw std::runtime_error("cannot create directory '" + path + "': " + ec.message());
}

}  // namespace laof::service
