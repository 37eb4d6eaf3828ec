#include "flow/estimator.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/optflow.hpp>
#include <opencv2/video/tracking.hpp>
#include <stdexcept>

#include "flow/opencv_threads.h"

namespace laof::flow {
namespace {

void check_pair(const MotionInput& in, const std::string& who) {
  if (in.frame0.type() != CV_8UC3 || in.frame1.type() != CV_8UC3)
    throw std::invalid_argument(who + ": frames must be CV_8UC3 RGB");
  if (in.frame0.size() != in.frame1.size())
    throw std::invalid_argument(who + ": frames differ in size");
}

class DisEstimator final : public Estimator {
 public:
  DisEstimator(std::string name, int preset)
      : name_(std::move(name)), dis_(cv::DISOpticalFlow::create(preset)) {}
  std::string name() const override { return name_; }
  Output output() const override { return Output::kFlow; }
  cv::Mat estimate(const MotionInput& in) override {
    check_pair(in, name_);
    cv::Mat flow;
    dis_->calc(to_grey(in.frame0), to_grey(in.frame1), flow);
    return flow;
  }

 private:
  std::string name_;
  cv::Ptr<cv::DISOpticalFlow> dis_;
};

class FarnebackEstimator final : public Estimator {
 public:
  std::string name() const override { return "farneback"; }
  Output output() const override { return Output::kFlow; }
  cv::Mat estimate(const MotionInput& in) override {
    check_pair(in, "farneback");
    cv::Mat flow;
    cv::calcOpticalFlowFarneback(to_grey(in.frame0), to_grey(in.frame1), flow, 0.5, 3, 15, 3, 5,
                                 1.2, 0);
    return flow;
  }
};

class Tvl1Estimator final : public Estimator {
 public:
  Tvl1Estimator() : tvl1_(cv::optflow::createOptFlow_DualTVL1()) { tvl1_->setScaleStep(0.5); }
  std::string name() const override { return "tvl1"; }
  Output output() const override { return Output::kFlow; }
  cv::Mat estimate(const MotionInput& in) override {
    check_pair(in, "tvl1");
    cv::Mat flow;
    tvl1_->calc(to_grey(in.frame0), to_grey(in.frame1), flow);
    return flow;
  }

 private:
  cv::Ptr<cv::optflow::DualTVL1OpticalFlow> tvl1_;
};

class OracleEstimator final : public Estimator {
 public:
  std::string name() const override { return "oracle"; }
  Output output() const override { return Output::kFlow; }
  cv::Mat estimate(const MotionInput& in) override {
    if (in.gt_flow.empty())
      throw std::invalid_argument("oracle: the trajectory has no gt_flow (ground truth)");
    if (in.gt_flow.type() != CV_32FC2)
      throw std::invalid_argument("oracle: gt_flow must be CV_32FC2");
    return in.gt_flow.clone();
  }
};

class DiffEstimator final : public Estimator {
 public:
  std::string name() const override { return "diff"; }
  Output output() const override { return Output::kRgb; }
  cv::Mat estimate(const MotionInput& in) override {
    check_pair(in, "diff");
    cv::Mat d;
    cv::absdiff(in.frame1, in.frame0, d);
    return d;
  }
};

}  // namespace

cv::Mat to_grey(const cv::Mat& rgb) {
  cv::Mat g;
  cv::cvtColor(rgb, g, cv::COLOR_RGB2GRAY);
  return g;
}

const std::vector<std::string>& estimator_names() {
  static const std::vector<std::string> names{
      "dis-ultrafast", "dis-fast", "dis-medium", "farneback", "tvl1", "oracle", "diff"};
  return names;
}

const std::vector<std::string>& real_estimator_names() {
  static const std::vector<std::string> names{"dis-ultrafast", "dis-fast", "dis-medium",
                                              "farneback", "tvl1"};
  return names;
}

std::unique_ptr<Estimator> make_estimator(const std::string& name) {
  single_threaded_opencv();
  if (name == "dis-ultrafast")
    return std::make_unique<DisEstimator>(name, cv::DISOpticalFlow::PRESET_ULTRAFAST);
  if (name == "dis-fast")
    return std::make_unique<DisEstimator>(name, cv::DISOpticalFlow::PRESET_FAST);
  if (name == "dis-medium")
    return std::make_unique<DisEstimator>(name, cv::DISOpticalFlow::PRESET_MEDIUM);
  if (name == "farneback") return std::make_unique<FarnebackEstimator>();
  if (name == "tvl1") return std::make_unique<Tvl1Estimator>();
  if (name == "oracle") return std::make_unique<OracleEstimator>();
  if (name == "diff") return std::make_unique<DiffEstimator>();
  std::string known;
  for (const auto& n : estimator_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown flow estimator '" + name + "' (known: " + known + ")");
}

}  // namespace laof::flow
