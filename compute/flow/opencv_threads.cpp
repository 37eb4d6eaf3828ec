#include "flow/opencv_threads.h"

#include <mutex>
#include <opencv2/core.hpp>

namespace laof::flow {

void single_threaded_opencv() {
  // Once per process: setNumThreads is not safe to call while other threads run OpenCV code.
  static std::once_flag once;
  std::call_once(once, [] { cv::setNumThreads(0); });
}

}  // namespace laof::flow
