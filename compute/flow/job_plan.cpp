#include "flow/job_plan.h"

#include <exception>
#include <filesystem>
#include <system_error>

namespace laof::flow::detail {
namespace fs = std::filesystem;

data::Attributes part_attributes(const FlowSettings& s, const SourceInfo& src) {
  data::Attributes a = s.attributes();
  a["source"] = fs::path(src.path).filename().string();
  a["source_stamp"] = src.stamp;
  return a;
}

bool usable_part(const std::string& path, const data::Attributes& want, int begin, int end,
                 FlowPart* out) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return false;
  try {
    FlowPart p = read_part_file(path);
    if (p.attributes != want || p.begin != begin || p.end != end) return false;
    if (out) *out = std::move(p);
    return true;
  } catch (const std::exception&) {
    return false;  // corrupt or stale: recomputed
  }
}

void remove_parts_of(const std::string& file) {
  const fs::path dir = fs::path(file).parent_path() / ".flow-parts";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return;
  // Its parts and the hidden temporaries of part writers that were killed (io/atomic_file.h).
  const std::string prefix = fs::path(file).filename().string() + ".";
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind(prefix, 0) == 0 || n.rfind("." + prefix, 0) == 0) fs::remove(e.path(), ec);
  }
  if (fs::is_empty(dir, ec)) fs::remove(dir, ec);
}

int chunk_of(const FileWork& f, int index) {
  for (size_t c = 0; c < f.chunks.size(); ++c)
    if (index >= f.chunks[c].first && index < f.chunks[c].second) return static_cast<int>(c);
  return -1;
}

void say(const JobOptions& o, const std::string& s) {
  if (o.log) o.log(s);
}

std::vector<FileWork> plan_files(const std::vector<std::string>& files, const JobOptions& o,
                                 JobReport& rep) {
  std::vector<FileWork> work;
  for (const std::string& file : files) {
    try {
      SourceInfo src = inspect_source(file);
      if (o.settings.recorded_in(src.attributes)) {
        ++rep.skipped;
        remove_parts_of(file);  // leftovers of a run killed after its rename
        say(o, file + ": finished, skipped");
        continue;
      }
      FileWork f;
      f.path = file;
      f.want = part_attributes(o.settings, src);
      const int n = static_cast<int>(src.groups.size());
      f.chunks = chunk_ranges(n, o.chunk);
      f.chunk_left.assign(f.chunks.size(), 0);
      for (size_t c = 0; c < f.chunks.size(); ++c) {
        const auto [b, e] = f.chunks[c];
        if (usable_part(part_file_path(file, b, e), f.want, b, e, nullptr)) {
          ++rep.parts_reused;
        } else {
          f.chunk_left[c] = e - b;
          ++f.chunks_left;
          f.todo.push_back(c);
        }
      }
      f.in_memory = f.chunks.size() == 1 && f.chunks_left == 1;
      f.flows.resize(static_cast<size_t>(n));
      f.kept.assign(f.chunks.size(), 0);
      f.T.assign(static_cast<size_t>(n), 0);
      f.H = f.W = f.T;
      f.src = std::move(src);
      work.push_back(std::move(f));
    } catch (const std::exception& e) {
      rep.failed.emplace_back(file, e.what());
      say(o, file + ": FAILED: " + e.what());
    }
  }
  return work;
}

}  // namespace laof::flow::detail
