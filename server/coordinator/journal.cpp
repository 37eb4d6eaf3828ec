#include "coordinator/journal.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "io/atomic_file.h"
#include "io/files.h"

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

bool needs_escape(unsigned char c) {
  return c < 0x20 || c == 0x7f;
}

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

std::string encode_journal_record(const std::string& record) {
  bool plain = record.empty() || record[0] != '\\';
  for (char c : record)
    if (needs_escape(static_cast<unsigned char>(c))) plain = false;
  if (plain) return record;
  static const char* hex = "0123456789abcdef";
  std::string out = "\\";
  out.reserve(record.size() + record.size() / 4 + 2);
  for (char ch : record) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '\\') {
      out += "\\\\";
    } else if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else if (c == '\t') {
      out += "\\t";
    } else if (needs_escape(c)) {
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 15];
    } else {
      out += ch;
    }
  }
  return out;
}

bool decode_journal_record(const std::string& line, std::string& record) {
  if (line.empty() || line[0] != '\\') {
    record = line;  // written as it is (and every record of journals before the encoding)
    return true;
  }
  record.clear();
  record.reserve(line.size());
  for (size_t i = 1; i < line.size(); ++i) {
    if (line[i] != '\\') {
      record += line[i];
      continue;
    }
    if (++i >= line.size()) return false;
    switch (line[i]) {
      case '\\':
        record += '\\';
        break;
      case 'n':
        record += '\n';
        break;
      case 'r':
        record += '\r';
        break;
      case 't':
        record += '\t';
        break;
      case 'x': {
        const int hi = i + 1 < line.size() ? hex_digit(line[i + 1]) : -1;
        const int lo = i + 2 < line.size() ? hex_digit(line[i + 2]) : -1;
        if (hi < 0 || lo < 0) return false;
        record += static_cast<char>(hi * 16 + lo);
        i += 2;
        break;
      }
      default:
        return false;
    }
  }
  return true;
}

JournalState replay_journal(const std::string& text) {
  JournalState st;
  size_t pos = 0;
  while (pos < text.size()) {
    const size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) {  // torn last record
      st.skipped.push_back(text.substr(pos));
      break;
    }
    const std::string raw = text.substr(pos, nl - pos);
    pos = nl + 1;
    if (raw.empty()) continue;
    std::string line;
    if (!decode_journal_record(raw, line)) {
      st.skipped.push_back(raw);
      continue;
    }
    const auto f = fields(line, 1);
    const std::string& rec = f[0];
    bool ok = false;
    if (rec == "submitted") {
      const auto g = fields(line, 3);
      ok = g.size() == 4 && to_i64(g[1], st.seq) && to_i64(g[2], st.submitted_ms);
      if (ok) st.request_id = g[3];
    } else if (rec == "owner") {
      const auto g = fields(line, 1);
      ok = g.size() == 2 && !g[1].empty();
      if (ok) st.owner = g[1];
    } else if (rec == "state") {
      const auto g = fields(line, 2);
      const auto state = g.size() >= 2 ? parse_enum<JobState>(g[1]) : std::nullopt;
      ok = state && *state != JobState::kRejected;
      if (ok) {
        st.state = *state;
        st.message = g.size() > 2 ? g[2] : "";
      }
    } else if (rec == "task") {
      const auto g = fields(line, 3);
      int64_t idx = 0;
      const auto kind = g.size() >= 3 ? parse_enum<TaskKind>(g[1]) : std::nullopt;
      ok = kind && to_i64(g[2], idx);
      if (ok) st.tasks_done.insert({*kind, idx});
    } else if (rec == "step") {  // progress of a stepwise job; the resume point is the checkpoint
      const auto g = fields(line, 2);
      int64_t step = 0;
      ok = g.size() == 3 && to_i64(g[1], step) && step >= 0;
    } else if (rec == "rollback") {  // progress only, like step
      const auto g = fields(line, 1);
      int64_t step = 0;
      ok = g.size() == 2 && to_i64(g[1], step) && step >= 0;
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
  return replay_journal(io::read_file(path));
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
  const std::string line = encode_journal_record(record) + "\n";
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

}  // namespace laof::service
