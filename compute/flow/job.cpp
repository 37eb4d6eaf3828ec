#include "flow/job.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "data/dataset.h"
#include "flow/flow_file.h"
#include "flow/opencv_threads.h"

namespace laof::flow {
namespace fs = std::filesystem;

namespace {

data::Attributes part_attributes(const FlowSettings& s, const SourceInfo& src) {
  data::Attributes a = s.attributes();
  a["source"] = fs::path(src.path).filename().string();
  a["source_stamp"] = src.stamp;
  return a;
}

}  // namespace

std::string part_file_path(const std::string& file, int begin, int end) {
  const fs::path p(file);
  return (p.parent_path() / ".flow-parts" /
          (p.filename().string() + "." + std::to_string(begin) + "-" + std::to_string(end) +
           ".part"))
      .string();
}

std::vector<std::pair<int, int>> chunk_ranges(int trajectories, int chunk) {
  if (chunk < 1) throw std::invalid_argument("chunk_ranges: chunk must be >= 1");
  std::vector<std::pair<int, int>> out;
  for (int b = 0; b < trajectories; b += chunk)
    out.emplace_back(b, std::min(trajectories, b + chunk));
  return out;
}

namespace {

std::string part_path(const std::string& file, int begin, int end) {
  return part_file_path(file, begin, end);
}

FlowPart compute_part(const SourceInfo& src, int begin, int end, const FlowSettings& s,
                      FlowPipeline& pipeline) {
  FlowPart part;
  part.attributes = part_attributes(s, src);
  part.begin = begin;
  part.end = end;
  const auto trajs = read_for_flow(src.path, src.groups, begin, end, s);
  for (int i = begin; i < end; ++i) {
    const data::Trajectory& tr = trajs[static_cast<size_t>(i - begin)];
    const std::string& g = src.groups[static_cast<size_t>(i)];
    try {
      part.flows.push_back(pipeline.run(tr));
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(src.path + ": group '" + g + "': " + e.what());
    }
    part.groups.push_back(g);
    part.T.push_back(tr.T);
    part.H.push_back(tr.H);
    part.W.push_back(tr.W);
  }
  return part;
}

// A part file that is complete and made for this source version and these settings.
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
  const std::string prefix = fs::path(file).filename().string() + ".";
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind(prefix, 0) == 0) fs::remove(e.path(), ec);
  }
  if (fs::is_empty(dir, ec)) fs::remove(dir, ec);
}

void say(const JobOptions& o, const std::string& s) {
  if (o.log) o.log(s);
}

}  // namespace

std::vector<std::string> dataset_files(const std::string& dir_or_file) {
  std::error_code ec;
  if (fs::is_regular_file(dir_or_file, ec)) return {dir_or_file};
  if (!fs::is_directory(dir_or_file, ec))
    throw std::runtime_error(dir_or_file + ": no such dataset directory or file");
  std::vector<std::string> files;
  const fs::path manifest = fs::path(dir_or_file) / data::kManifestName;
  if (fs::exists(manifest, ec)) {
    // The manifest's order; the files themselves are opened later, one by one, so that a
    // corrupt one is reported without stopping the others.
    for (const data::ManifestFile& f : data::read_manifest(manifest.string()).files)
      files.push_back((fs::path(dir_or_file) / f.path).string());
    return files;
  }
  // No manifest (the paper's files): *.hdf5 / *.h5 in name order, as data::Dataset scans.
  for (const auto& e : fs::directory_iterator(dir_or_file)) {
    const std::string n = e.path().filename().string(), ext = e.path().extension().string();
    if (n.empty() || n[0] == '.' || !e.is_regular_file()) continue;
    if (ext == ".h5" || ext == ".hdf5") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

bool flow_finished(const std::string& file, const FlowSettings& s) {
  return s.recorded_in(inspect_source(file).attributes);
}

FlowPart process_trajectories(const std::string& file, int begin, int end, const FlowSettings& s,
                              FlowPipeline* pipeline) {
  const SourceInfo src = inspect_source(file);
  if (begin < 0 || end < begin || end > static_cast<int>(src.groups.size()))
    throw std::invalid_argument(file + ": trajectories [" + std::to_string(begin) + ", " +
                                std::to_string(end) + ") out of range (file has " +
                                std::to_string(src.groups.size()) + ")");
  std::unique_ptr<FlowPipeline> own;
  if (!pipeline) {
    own = std::make_unique<FlowPipeline>(s);
    pipeline = own.get();
  }
  return compute_part(src, begin, end, s, *pipeline);
}

namespace {

// A blocking FIFO; capacity 0 = unbounded. close() wakes every waiter; pop() then drains
// what is left and returns false when empty.
template <typename T>
class Queue {
 public:
  explicit Queue(size_t capacity = 0) : cap_(capacity) {}
  void push(T v) {
    std::unique_lock<std::mutex> lock(mu_);
    not_full_.wait(lock, [&] { return closed_ || cap_ == 0 || q_.size() < cap_; });
    q_.push_back(std::move(v));
    not_empty_.notify_one();
  }
  bool pop(T& out) {
    std::unique_lock<std::mutex> lock(mu_);
    not_empty_.wait(lock, [&] { return closed_ || !q_.empty(); });
    if (q_.empty()) return false;
    out = std::move(q_.front());
    q_.pop_front();
    not_full_.notify_one();
    return true;
  }
  void close() {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
    not_empty_.notify_all();
    not_full_.notify_all();
  }

 private:
  size_t cap_;
  std::deque<T> q_;
  std::mutex mu_;
  std::condition_variable not_empty_, not_full_;
  bool closed_ = false;
};

// What the job knows about one file that is not finished yet.
struct FileWork {
  std::string path;
  SourceInfo src;
  data::Attributes want;  // part attributes
  std::vector<std::pair<int, int>> chunks;
  std::vector<size_t> todo;     // chunks to compute; fixed after planning (the reader thread
                                // reads it while the writer updates the fields below)
  std::vector<int> chunk_left;  // trajectories still to compute per chunk
  int chunks_left = 0;
  bool in_memory = false;             // one chunk, merged without a part file
  std::vector<TrajectoryFlow> flows;  // per trajectory of a pending chunk
  std::vector<int> T, H, W;
  std::string error;
};

struct Task {  // reader -> compute
  size_t file = 0;
  int index = 0;
  data::Trajectory traj;
};

struct Event {  // reader / compute -> writer
  enum class Kind { kResult, kError, kNoWork } kind = Kind::kResult;
  size_t file = 0;
  int index = 0;
  TrajectoryFlow flow;
  int T = 0, H = 0, W = 0;
  std::string error;
};

int chunk_of(const FileWork& f, int index) {
  for (size_t c = 0; c < f.chunks.size(); ++c)
    if (index >= f.chunks[c].first && index < f.chunks[c].second) return static_cast<int>(c);
  return -1;
}

}  // namespace

// The job runs as three stages connected by queues:
//   reader  (1 thread)          reads the trajectories still to compute, file by file, in
//                               order, one at a time (the queue holds at most threads + 1);
//   compute (o.threads threads)  one FlowPipeline each: estimate, colour, mask;
//   writer  (this thread)       collects the outputs; writes a chunk's part file when the
//                               chunk is complete; merges a file when all its chunks are.
// So reading and writing overlap the estimators. Which thread computed what does not matter:
// outputs are keyed by (file, trajectory) and every trajectory is computed on its own.
JobReport run_flow_job(const std::string& dir_or_file, const JobOptions& o) {
  single_threaded_opencv();
  o.settings.validate();
  if (o.threads < 1) throw std::invalid_argument("flow job: threads must be >= 1");
  if (o.chunk < 1) throw std::invalid_argument("flow job: chunk must be >= 1");
  const auto t_start = std::chrono::steady_clock::now();
  JobReport rep;
  const std::vector<std::string> files = dataset_files(dir_or_file);
  rep.files = static_cast<int>(files.size());

  // 1. Plan: which files and chunks need work.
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
        if (usable_part(part_path(file, b, e), f.want, b, e, nullptr)) {
          ++rep.parts_reused;
        } else {
          f.chunk_left[c] = e - b;
          ++f.chunks_left;
          f.todo.push_back(c);
        }
      }
      f.in_memory = f.chunks.size() == 1 && f.chunks_left == 1;
      f.flows.resize(static_cast<size_t>(n));
      f.T.assign(static_cast<size_t>(n), 0);
      f.H = f.W = f.T;
      f.src = std::move(src);
      work.push_back(std::move(f));
    } catch (const std::exception& e) {
      rep.failed.emplace_back(file, e.what());
      say(o, file + ": FAILED: " + e.what());
    }
  }

  // 2. Run the stages.
  Queue<Task> tasks(static_cast<size_t>(o.threads) + 1);
  Queue<Event> events;
  std::thread reader([&] {
    for (size_t fi = 0; fi < work.size(); ++fi) {
      const FileWork& f = work[fi];
      if (f.todo.empty()) {
        events.push({Event::Kind::kNoWork, fi, 0, {}, 0, 0, 0, {}});
        continue;
      }
      try {
        const FlowSourceReader r(f.path, o.settings);
        for (const size_t c : f.todo) {
          for (int i = f.chunks[c].first; i < f.chunks[c].second; ++i)
            tasks.push({fi, i, r.read(f.src.groups[static_cast<size_t>(i)])});
        }
      } catch (const std::exception& e) {
        events.push({Event::Kind::kError, fi, 0, {}, 0, 0, 0, e.what()});
      }
    }
    tasks.close();
  });
  std::vector<std::thread> computers;
  std::atomic<int> running{o.threads};
  for (int w = 0; w < o.threads; ++w)
    computers.emplace_back([&] {
      FlowPipeline pipeline(o.settings);
      Task t;
      while (tasks.pop(t)) {
        Event ev{Event::Kind::kResult, t.file, t.index, {}, t.traj.T, t.traj.H, t.traj.W, {}};
        try {
          ev.flow = pipeline.run(t.traj);
        } catch (const std::exception& e) {
          ev.kind = Event::Kind::kError;
          ev.error = work[t.file].path + ": group '" +
                     work[t.file].src.groups[static_cast<size_t>(t.index)] + "': " + e.what();
        }
        events.push(std::move(ev));
      }
      if (--running == 0) events.close();
    });

  // The writer: this thread.
  auto merge = [&](FileWork& f) {
    size_t part_idx = 0;
    FlowPart current;
    auto flow_of = [&](size_t i) -> const TrajectoryFlow& {
      if (f.in_memory) return f.flows[i];
      while (static_cast<int>(i) >= current.end || current.flows.empty()) {
        const auto [b, e] = f.chunks[part_idx++];
        if (!usable_part(part_path(f.path, b, e), f.want, b, e, &current))
          throw std::runtime_error(part_path(f.path, b, e) + ": flow part vanished or changed");
      }
      return current.flows[i - static_cast<size_t>(current.begin)];
    };
    write_flow_outputs(f.src, flow_of, o.settings.attributes());
    remove_parts_of(f.path);
    ++rep.written;
    say(o, f.path + ": wrote obs_of, obs_sam, mask_nums for " +
               std::to_string(f.src.groups.size()) + " trajectories (" + o.settings.describe() +
               ")");
  };
  auto fail_file = [&](FileWork& f, const std::string& msg) {
    if (!f.error.empty()) return;
    f.error = msg;
    rep.failed.emplace_back(f.path, msg);
    say(o, f.path + ": FAILED: " + msg);
    std::vector<TrajectoryFlow>().swap(f.flows);
  };
  Event ev;
  while (events.pop(ev)) {
    FileWork& f = work[ev.file];
    if (!f.error.empty()) continue;
    try {
      if (ev.kind == Event::Kind::kError) {
        fail_file(f, ev.error);
        continue;
      }
      if (ev.kind == Event::Kind::kResult) {
        const size_t i = static_cast<size_t>(ev.index);
        f.flows[i] = std::move(ev.flow);
        f.T[i] = ev.T;
        f.H[i] = ev.H;
        f.W[i] = ev.W;
        rep.trajectories += 1;
        rep.frames += ev.T;
        const int c = chunk_of(f, ev.index);
        if (--f.chunk_left[static_cast<size_t>(c)] > 0) continue;
        ++rep.parts_computed;
        --f.chunks_left;
        if (!f.in_memory) {
          const auto [b, e] = f.chunks[static_cast<size_t>(c)];
          FlowPart part;
          part.attributes = f.want;
          part.begin = b;
          part.end = e;
          for (int k = b; k < e; ++k) {
            const size_t kk = static_cast<size_t>(k);
            part.groups.push_back(f.src.groups[kk]);
            part.T.push_back(f.T[kk]);
            part.H.push_back(f.H[kk]);
            part.W.push_back(f.W[kk]);
            part.flows.push_back(std::move(f.flows[kk]));
          }
          write_part_file(part_path(f.path, b, e), part);
        }
        if (f.chunks_left > 0) continue;
      }
      merge(f);  // kNoWork, or the last chunk is in
      std::vector<TrajectoryFlow>().swap(f.flows);
    } catch (const std::exception& e) {
      fail_file(f, e.what());
    }
  }
  reader.join();
  for (auto& t : computers) t.join();
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return rep;
}

}  // namespace laof::flow
