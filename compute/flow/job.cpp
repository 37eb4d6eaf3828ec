#include "flow/job.h"

#include <malloc.h>
#include <pthread.h>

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
  // Its parts and the hidden temporaries of part writers that were killed (io/atomic_file.h).
  const std::string prefix = fs::path(file).filename().string() + ".";
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind(prefix, 0) == 0 || n.rfind("." + prefix, 0) == 0) fs::remove(e.path(), ec);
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
    // corrupt one is reported without stopping the others. A file split by trajectory is
    // listed twice (train and test groups): it is one file here.
    for (const data::ManifestFile& f : data::read_manifest(manifest.string()).files) {
      const std::string p = (fs::path(dir_or_file) / f.path).string();
      if (std::find(files.begin(), files.end(), p) == files.end()) files.push_back(p);
    }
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
  // Pushes only when there is room (never waits); false when full or closed.
  bool try_push(T& v) {
    std::lock_guard<std::mutex> lock(mu_);
    if (closed_ || (cap_ != 0 && q_.size() >= cap_)) return false;
    q_.push_back(std::move(v));
    not_empty_.notify_one();
    return true;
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
  std::vector<TrajectoryFlow> flows;  // per trajectory of a pending or kept chunk
  std::vector<char> kept;             // per chunk: written as a part and still in flows
  size_t kept_bytes = 0;
  std::vector<int> T, H, W;
  std::string error;
};

struct Task {  // reader -> compute
  size_t file = 0;
  int index = 0;
  data::Trajectory traj;
  std::vector<MaskResult> masks;  // computed by the reader (FlowPipeline::masks)
  std::string error;              // the masks failed
};

struct Event {  // reader / compute -> writer
  enum class Kind { kResult, kError, kNoWork } kind = Kind::kResult;
  size_t file = 0;
  int index = 0;
  TrajectoryFlow flow;
  int T = 0, H = 0, W = 0;
  std::string error;
};

// One trajectory between the compute threads and the colour threads.
struct InFlight {
  Task task;
  TrajectoryFlow out;
  std::atomic<int> left{1};  // steps still to colour, + 1 while the compute thread queues them
  std::atomic<bool> failed{false};
  std::mutex mu;
  std::string error;  // the first failure; read once `left` is 0
  void fail(const std::string& e) {
    std::lock_guard<std::mutex> lock(mu);
    if (error.empty()) error = e.empty() ? std::string("unknown error") : e;
    failed = true;
  }
};

struct Step {  // compute -> colour: the estimator's output of step t
  std::shared_ptr<InFlight> traj;
  int t = 0;
  cv::Mat motion;
};

// Render buffers handed back by the compute threads for the reader to fill again, so that a
// trajectory's obs_render (T*R*R*3 bytes, mostly above malloc's mmap threshold) costs no
// fresh pages and no zeroing.
class BufferPool {
 public:
  explicit BufferPool(size_t keep) : keep_(keep) {}
  std::vector<uint8_t> take() {
    std::lock_guard<std::mutex> lock(mu_);
    if (free_.empty()) return {};
    std::vector<uint8_t> v = std::move(free_.back());
    free_.pop_back();
    return v;
  }
  void give(std::vector<uint8_t> v) {
    if (v.empty()) return;
    std::lock_guard<std::mutex> lock(mu_);
    if (free_.size() < keep_) free_.push_back(std::move(v));
  }

 private:
  size_t keep_;
  std::mutex mu_;
  std::vector<std::vector<uint8_t>> free_;
};

// Names the calling thread (seen in top -H, perf, gdb).
void name_thread(const char* name) {
  pthread_setname_np(pthread_self(), name);
}

int chunk_of(const FileWork& f, int index) {
  for (size_t c = 0; c < f.chunks.size(); ++c)
    if (index >= f.chunks[c].first && index < f.chunks[c].second) return static_cast<int>(c);
  return -1;
}

}  // namespace

// The job runs as four stages connected by queues:
//   reader  (1 thread)          reads the trajectories still to compute, file by file, in
//                               order, one at a time (the queue holds at most threads + 1),
//                               and segments their masks (FlowPipeline::masks);
//   compute (o.threads threads)  one FlowPipeline (estimator) each: estimates every step of a
//                               trajectory and queues the outputs for the colour threads; when
//                               that queue is full it colours the step itself;
//   colour  (colour_threads)    colour_step: flow -> RGB at the stored size, mask applied;
//   writer  (this thread)       collects the outputs; writes a chunk's part file when the
//                               chunk is complete; merges a file when all its chunks are.
// So reading, colouring and writing overlap the estimators. Which thread computed what does not
// matter: outputs are keyed by (file, trajectory, step) and every step is a pure function of
// the trajectory and the settings.
void keep_freed_memory() {
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
}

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

  // 2. Run the stages.
  const int colour_threads = o.colour_threads < 0 ? o.threads : o.colour_threads;
  Queue<Task> tasks(static_cast<size_t>(o.threads) + 1);
  Queue<Step> steps(static_cast<size_t>(8 * std::max(1, colour_threads)));
  Queue<Event> events;
  BufferPool buffers(static_cast<size_t>(o.threads) + 3);
  // The reader also segments the masks: they depend on the frames only, and the reader waits
  // on I/O anyway, so the compute threads only estimate.
  const FlowPipeline mask_maker(o.settings);
  std::thread reader([&] {
    name_thread("flow-read");
    for (size_t fi = 0; fi < work.size(); ++fi) {
      const FileWork& f = work[fi];
      if (f.todo.empty()) {
        events.push({Event::Kind::kNoWork, fi, 0, {}, 0, 0, 0, {}});
        continue;
      }
      try {
        const FlowSourceReader r(f.path, o.settings);
        for (const size_t c : f.todo) {
          for (int i = f.chunks[c].first; i < f.chunks[c].second; ++i) {
            Task t{fi, i, r.read(f.src.groups[static_cast<size_t>(i)], buffers.take()), {}, {}};
            try {
              t.masks = mask_maker.masks(t.traj);
            } catch (const std::exception& e) {
              t.error = e.what();
            }
            tasks.push(std::move(t));
          }
        }
      } catch (const std::exception& e) {
        events.push({Event::Kind::kError, fi, 0, {}, 0, 0, 0, e.what()});
      }
    }
    tasks.close();
  });
  // The last of a trajectory's steps (or its compute thread, whichever ends later) reports it.
  auto finish_one = [&](const std::shared_ptr<InFlight>& st) {
    if (--st->left > 0) return;
    const Task& t = st->task;
    Event ev{Event::Kind::kResult, t.file, t.index, {}, t.traj.T, t.traj.H, t.traj.W, {}};
    if (!st->failed) {
      ev.flow = std::move(st->out);
    } else {
      ev.kind = Event::Kind::kError;
      ev.error = work[t.file].path + ": group '" +
                 work[t.file].src.groups[static_cast<size_t>(t.index)] + "': " + st->error;
    }
    events.push(std::move(ev));
  };
  auto colour = [&](Step& s) {
    InFlight& st = *s.traj;
    const data::Trajectory& tr = st.task.traj;
    try {
      const size_t frame = static_cast<size_t>(tr.H) * static_cast<size_t>(tr.W) * 3;
      colour_step(o.settings, s.motion, st.task.masks[static_cast<size_t>(s.t)].mask, tr.H, tr.W,
                  st.out.obs_of.data() + static_cast<size_t>(s.t) * frame,
                  st.out.obs_sam.data() + static_cast<size_t>(s.t) * frame);
    } catch (const std::exception& e) {
      st.fail(e.what());
    }
    s.motion.release();
    finish_one(s.traj);
  };
  std::atomic<int> computing{o.threads}, producing{o.threads + colour_threads};
  std::vector<std::thread> computers;
  for (int w = 0; w < o.threads; ++w)
    computers.emplace_back([&] {
      name_thread("flow-estimate");
      FlowPipeline pipeline(o.settings);
      Task t;
      while (tasks.pop(t)) {
        auto st = std::make_shared<InFlight>();
        st->task = std::move(t);
        data::Trajectory& tr = st->task.traj;
        try {
          if (!st->task.error.empty()) throw std::invalid_argument(st->task.error);
          pipeline.check(tr);
          if (st->task.masks.size() != static_cast<size_t>(tr.T))
            throw std::invalid_argument("flow job: masks must have one entry per step");
          const size_t frame = static_cast<size_t>(tr.H) * static_cast<size_t>(tr.W) * 3;
          st->out.obs_of.assign(static_cast<size_t>(tr.T) * frame, 0);
          st->out.obs_sam.assign(static_cast<size_t>(tr.T) * frame, 0);
          st->out.mask_nums.resize(static_cast<size_t>(tr.T));
          for (int k = 0; k < tr.T; ++k)
            st->out.mask_nums[static_cast<size_t>(k)] =
                st->task.masks[static_cast<size_t>(k)].components;
          const bool needs_frames = o.settings.estimator != "oracle";
          const ComputeFrames frames(tr, needs_frames ? o.settings.scale : 1);
          auto frame_at = [&](int k) { return needs_frames ? frames.frame(k) : cv::Mat(); };
          cv::Mat next = frame_at(0);
          for (int k = 0; k + 1 < tr.T; ++k) {
            const cv::Mat cur = next;
            next = frame_at(k + 1);
            ++st->left;
            Step s{st, k, pipeline.estimate(cur, next, gt_flow_view(tr, k))};
            if (colour_threads == 0 || !steps.try_push(s)) colour(s);  // busy: do it here
            if (st->failed) break;
          }
        } catch (const std::exception& e) {
          st->fail(e.what());
        }
        buffers.give(std::move(tr.obs_render));  // the colour steps do not need the renders
        finish_one(st);
      }
      if (--computing == 0) steps.close();
      if (--producing == 0) events.close();
    });
  std::vector<std::thread> colourers;
  for (int w = 0; w < colour_threads; ++w)
    colourers.emplace_back([&] {
      name_thread("flow-colour");
      single_threaded_opencv();
      Step s;
      while (steps.pop(s)) colour(s);
      if (--producing == 0) events.close();
    });

  // The writer: this thread. Parts computed in this run stay in memory for the merge (up to
  // kKeepBytes in all), so they are written but not read back; the others are read.
  constexpr size_t kKeepBytes = size_t{256} << 20;
  size_t kept_bytes = 0;
  auto release = [&](FileWork& f) {
    std::vector<TrajectoryFlow>().swap(f.flows);
    kept_bytes -= f.kept_bytes;
    f.kept_bytes = 0;
  };
  auto merge = [&](FileWork& f) {
    int loaded = -1;
    FlowPart current;
    auto flow_of = [&](size_t i) -> const TrajectoryFlow& {
      const int c = chunk_of(f, static_cast<int>(i));
      if (f.in_memory || f.kept[static_cast<size_t>(c)]) return f.flows[i];
      if (loaded != c) {
        const auto [b, e] = f.chunks[static_cast<size_t>(c)];
        if (!usable_part(part_path(f.path, b, e), f.want, b, e, &current))
          throw std::runtime_error(part_path(f.path, b, e) + ": flow part vanished or changed");
        loaded = c;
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
    release(f);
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
          size_t bytes = 0;
          for (const TrajectoryFlow& tf : part.flows) bytes += 2 * tf.obs_of.size();
          if (kept_bytes + bytes <= kKeepBytes) {
            for (int k = b; k < e; ++k)
              f.flows[static_cast<size_t>(k)] = std::move(part.flows[static_cast<size_t>(k - b)]);
            f.kept[static_cast<size_t>(c)] = 1;
            f.kept_bytes += bytes;
            kept_bytes += bytes;
          }
        }
        if (f.chunks_left > 0) continue;
      }
      merge(f);  // kNoWork, or the last chunk is in
      release(f);
    } catch (const std::exception& e) {
      fail_file(f, e.what());
    }
  }
  reader.join();
  for (auto& t : computers) t.join();
  for (auto& t : colourers) t.join();
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return rep;
}

}  // namespace laof::flow
