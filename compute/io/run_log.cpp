#include "io/run_log.h"

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "io/crc32c.h"
#include "io/json.h"
#include "laof/tensorboard.pb.h"

namespace laof::io {
namespace {
double now_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}
}  // namespace

RunLog::RunLog(const std::string& dir) {
  std::filesystem::create_directories(dir);
  const auto t = static_cast<long long>(now_seconds());
  events_path_ =
      (std::filesystem::path(dir) / ("events.out.tfevents." + std::to_string(t) + ".laof"))
          .string();
  jsonl_path_ = (std::filesystem::path(dir) / "metrics.jsonl").string();
  events_.open(events_path_, std::ios::binary | std::ios::app);
  jsonl_.open(jsonl_path_, std::ios::app);
  if (!events_ || !jsonl_) throw std::runtime_error(dir + ": cannot open run log files");
  tensorflow::Event e;
  e.set_wall_time(now_seconds());
  e.set_file_version("brain.Event:2");
  write_record(e.SerializeAsString());
}

void RunLog::write_record(const std::string& bytes) {
  const uint64_t len = bytes.size();
  unsigned char header[12];
  std::memcpy(header, &len, 8);  // little-endian hosts only (x86-64, aarch64)
  const uint32_t lc = masked_crc32c(header, 8);
  std::memcpy(header + 8, &lc, 4);
  const uint32_t dc = masked_crc32c(bytes.data(), bytes.size());
  events_.write(reinterpret_cast<const char*>(header), 12);
  events_.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  events_.write(reinterpret_cast<const char*>(&dc), 4);
  events_.flush();
}

void RunLog::log(int64_t step, const std::vector<std::pair<std::string, double>>& scalars) {
  tensorflow::Event e;
  e.set_wall_time(now_seconds());
  e.set_step(step);
  Json line = {{"step", step}};
  for (const auto& [name, value] : scalars) {
    auto* v = e.mutable_summary()->add_value();
    v->set_tag(name);
    v->set_simple_value(static_cast<float>(value));
    line[name] = significant(value, 9);  // non-finite: null
  }
  write_record(e.SerializeAsString());
  jsonl_ << line.dump() << "\n";
  jsonl_.flush();
}

std::vector<std::pair<int64_t, std::vector<std::pair<std::string, float>>>> read_events(
    const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(path + ": cannot open");
  std::vector<std::pair<int64_t, std::vector<std::pair<std::string, float>>>> out;
  for (int64_t rec = 0;; ++rec) {
    unsigned char header[12];
    f.read(reinterpret_cast<char*>(header), 12);
    if (f.gcount() == 0) break;
    if (f.gcount() != 12)
      throw std::runtime_error(path + ": record " + std::to_string(rec) + " truncated header");
    uint64_t len;
    uint32_t lc;
    std::memcpy(&len, header, 8);
    std::memcpy(&lc, header + 8, 4);
    if (lc != masked_crc32c(header, 8))
      throw std::runtime_error(path + ": record " + std::to_string(rec) + " length CRC mismatch");
    if (len > (uint64_t{1} << 30))
      throw std::runtime_error(path + ": record " + std::to_string(rec) + " implausible length");
    std::string bytes(len, '\0');
    f.read(bytes.data(), static_cast<std::streamsize>(len));
    uint32_t dc = 0;
    f.read(reinterpret_cast<char*>(&dc), 4);
    if (!f || dc != masked_crc32c(bytes.data(), bytes.size()))
      throw std::runtime_error(path + ": record " + std::to_string(rec) +
                               " truncated or data CRC mismatch");
    tensorflow::Event e;
    if (!e.ParseFromString(bytes))
      throw std::runtime_error(path + ": record " + std::to_string(rec) + " is not an Event");
    if (!e.has_summary()) continue;
    std::vector<std::pair<std::string, float>> vals;
    for (const auto& v : e.summary().value()) vals.emplace_back(v.tag(), v.simple_value());
    out.emplace_back(e.step(), std::move(vals));
  }
  return out;
}

}  // namespace laof::io
