#include "flow/job_stages.h"

#include <pthread.h>

#include <algorithm>
#include <exception>
#include <stdexcept>

#include "flow/opencv_threads.h"

namespace laof::flow::detail {
namespace {

// Names the calling thread (seen in top -H, perf, gdb).
void name_thread(const char* name) {
  pthread_setname_np(pthread_self(), name);
}

}  // namespace

void InFlight::fail(const std::string& e) {
  std::lock_guard<std::mutex> lock(mu);
  if (error.empty()) error = e.empty() ? std::string("unknown error") : e;
  failed = true;
}

JobStages::JobStages(const std::vector<FileWork>& work, const JobOptions& o)
    : work_(work),
      o_(o),
      colour_threads_(o.colour_threads < 0 ? o.threads : o.colour_threads),
      tasks_(static_cast<size_t>(o.threads) + 1),
      steps_(static_cast<size_t>(8 * std::max(1, colour_threads_))),
      buffers_(static_cast<size_t>(o.threads) + 3),
      mask_maker_(o.settings),
      computing_(o.threads),
      producing_(o.threads + colour_threads_) {}

void JobStages::start() {
  reader_ = std::thread([this] { read(); });
  for (int w = 0; w < o_.threads; ++w) computers_.emplace_back([this] { compute(); });
  for (int w = 0; w < colour_threads_; ++w) colourers_.emplace_back([this] { colour_loop(); });
}

void JobStages::join() {
  reader_.join();
  for (auto& t : computers_) t.join();
  for (auto& t : colourers_) t.join();
}

void JobStages::read() {
  name_thread("flow-read");
  for (size_t fi = 0; fi < work_.size(); ++fi) {
    const FileWork& f = work_[fi];
    if (f.todo.empty()) {
      events_.push({Event::Kind::kNoWork, fi, 0, {}, 0, 0, 0, {}});
      continue;
    }
    try {
      const FlowSourceReader r(f.path, o_.settings);
      for (const size_t c : f.todo) {
        for (int i = f.chunks[c].first; i < f.chunks[c].second; ++i) {
          Task t{fi, i, r.read(f.src.groups[static_cast<size_t>(i)], buffers_.take()), {}, {}};
          try {
            t.masks = mask_maker_.masks(t.traj);
          } catch (const std::exception& e) {
            t.error = e.what();
          }
          tasks_.push(std::move(t));
        }
      }
    } catch (const std::exception& e) {
      events_.push({Event::Kind::kError, fi, 0, {}, 0, 0, 0, e.what()});
    }
  }
  tasks_.close();
}

void JobStages::compute() {
  name_thread("flow-estimate");
  FlowPipeline pipeline(o_.settings);
  Task t;
  while (tasks_.pop(t)) estimate(pipeline, t);
  if (--computing_ == 0) steps_.close();
  if (--producing_ == 0) events_.close();
}

void JobStages::estimate(FlowPipeline& pipeline, Task& t) {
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
      st->out.mask_nums[static_cast<size_t>(k)] = st->task.masks[static_cast<size_t>(k)].components;
    const bool needs_frames = o_.settings.estimator != "oracle";
    const ComputeFrames frames(tr, needs_frames ? o_.settings.scale : 1);
    auto frame_at = [&](int k) { return needs_frames ? frames.frame(k) : cv::Mat(); };
    cv::Mat next = frame_at(0);
    for (int k = 0; k + 1 < tr.T; ++k) {
      const cv::Mat cur = next;
      next = frame_at(k + 1);
      ++st->left;
      Step s{st, k, pipeline.estimate(cur, next, gt_flow_view(tr, k))};
      if (colour_threads_ == 0 || !steps_.try_push(s)) colour(s);  // busy: do it here
      if (st->failed) break;
    }
  } catch (const std::exception& e) {
    st->fail(e.what());
  }
  buffers_.give(std::move(tr.obs_render));  // the colour steps do not need the renders
  finish_one(st);
}

void JobStages::colour_loop() {
  name_thread("flow-colour");
  single_threaded_opencv();
  Step s;
  while (steps_.pop(s)) colour(s);
  if (--producing_ == 0) events_.close();
}

void JobStages::colour(Step& s) {
  InFlight& st = *s.traj;
  const data::Trajectory& tr = st.task.traj;
  try {
    const size_t frame = static_cast<size_t>(tr.H) * static_cast<size_t>(tr.W) * 3;
    colour_step(o_.settings, s.motion, st.task.masks[static_cast<size_t>(s.t)].mask, tr.H, tr.W,
                st.out.obs_of.data() + static_cast<size_t>(s.t) * frame,
                st.out.obs_sam.data() + static_cast<size_t>(s.t) * frame);
  } catch (const std::exception& e) {
    st.fail(e.what());
  }
  s.motion.release();
  finish_one(s.traj);
}

void JobStages::finish_one(const std::shared_ptr<InFlight>& st) {
  if (--st->left > 0) return;
  const Task& t = st->task;
  Event ev{Event::Kind::kResult, t.file, t.index, {}, t.traj.T, t.traj.H, t.traj.W, {}};
  if (!st->failed) {
    ev.flow = std::move(st->out);
  } else {
    ev.kind = Event::Kind::kError;
    ev.error = work_[t.file].path + ": group '" +
               work_[t.file].src.groups[static_cast<size_t>(t.index)] + "': " + st->error;
  }
  events_.push(std::move(ev));
}

}  // namespace laof::flow::detail
