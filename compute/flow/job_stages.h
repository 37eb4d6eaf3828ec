#pragma once
// The producing stages of a flow job (job.h, step 2), connected by WorkQueues:
//   reader  (1 thread)          reads the trajectories still to compute, file by file, in
//                               order, one at a time (its queue holds at most threads + 1),
//                               and segments their masks (FlowPipeline::masks);
//   compute (o.threads threads)  one FlowPipeline (estimator) each: estimates every step of a
//                               trajectory and queues the outputs for the colour threads; when
//                               that queue is full it colours the step itself;
//   colour  (colour_threads)    colour_step: flow -> RGB at the stored size, mask applied.
// Each finished trajectory (or a failure) becomes an Event for the writer (job_writer.h), which
// runs on the calling thread and pops events() until it is closed (every producer is done).
// Which thread computed what does not matter: outputs are keyed by (file, trajectory, step)
// and every step is a pure function of the trajectory and the settings.
#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "flow/buffer_pool.h"
#include "flow/job_plan.h"
#include "flow/work_queue.h"

namespace laof::flow::detail {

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
  void fail(const std::string& e);
};

struct Step {  // compute -> colour: the estimator's output of step t
  std::shared_ptr<InFlight> traj;
  int t = 0;
  cv::Mat motion;
};

// The reader, compute and colour threads over the planned work. `work` must outlive the
// stages; they read only its fields that planning fixed (path, src, chunks, todo).
class JobStages {
 public:
  JobStages(const std::vector<FileWork>& work, const JobOptions& o);
  JobStages(const JobStages&) = delete;
  JobStages& operator=(const JobStages&) = delete;

  // Starts every thread.
  void start();
  // The writer's input; closed when the last producer is done.
  WorkQueue<Event>& events() { return events_; }
  // Waits for every thread (after events() is drained).
  void join();

 private:
  void read();                                     // the reader thread
  void compute();                                  // one compute thread
  void estimate(FlowPipeline& pipeline, Task& t);  // one trajectory on a compute thread
  void colour_loop();                              // one colour thread
  void colour(Step& s);                            // one step, on whichever thread has it
  // The last of a trajectory's steps (or its compute thread, whichever ends later) reports it.
  void finish_one(const std::shared_ptr<InFlight>& st);

  const std::vector<FileWork>& work_;
  const JobOptions& o_;
  const int colour_threads_;
  WorkQueue<Task> tasks_;
  WorkQueue<Step> steps_;
  WorkQueue<Event> events_;
  BufferPool buffers_;
  // The reader also segments the masks: they depend on the frames only, and the reader waits
  // on I/O anyway, so the compute threads only estimate.
  const FlowPipeline mask_maker_;
  std::atomic<int> computing_, producing_;
  std::thread reader_;
  std::vector<std::thread> computers_, colourers_;
};

}  // namespace laof::flow::detail
