#pragma once
// OpenCV runs single-threaded inside laof_flow.
//
// Why: (1) determinism — an estimator's output must not depend on how OpenCV split the image
// into stripes, and must be the same whichever worker computed a trajectory; (2) the shard
// model — parallelism comes from processing trajectories side by side, one estimator instance
// per thread, never from OpenCV's internal pool fighting those threads for the cores.
//
// single_threaded_opencv() calls cv::setNumThreads(0) (OpenCV: "0 disables threading
// optimizations, all functions run sequentially"). The setting is process-wide; every factory
// in laof_flow (make_estimator, the job, eval, bench) calls it before any OpenCV work.
namespace laof::flow {

void single_threaded_opencv();

}  // namespace laof::flow
