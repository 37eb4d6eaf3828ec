#include "flow/metrics.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace laof::flow {

cv::Mat flow_to_size(const cv::Mat& flow, cv::Size size) {
  if (flow.type() != CV_32FC2) throw std::invalid_argument("flow_to_size: flow must be CV_32FC2");
  if (flow.size() == size) return flow;
  cv::Mat out;
  cv::resize(flow, out, size, 0, 0, cv::INTER_AREA);
  const float sx = static_cast<float>(size.width) / static_cast<float>(flow.cols);
  const float sy = static_cast<float>(size.height) / static_cast<float>(flow.rows);
  for (int y = 0; y < out.rows; ++y) {
    auto* p = out.ptr<cv::Vec2f>(y);
    for (int x = 0; x < out.cols; ++x) {
      p[x][0] *= sx;
      p[x][1] *= sy;
    }
  }
  return out;
}

void FlowErrors::add(const cv::Mat& est, const cv::Mat& gt, const cv::Mat& agent) {
  if (est.type() != CV_32FC2 || gt.type() != CV_32FC2 || est.size() != gt.size())
    throw std::invalid_argument("FlowErrors::add: need two CV_32FC2 flows of one size");
  if (!agent.empty() && (agent.type() != CV_8UC1 || agent.size() != gt.size()))
    throw std::invalid_argument("FlowErrors::add: agent mask must be CV_8UC1 at the flow size");
  const double deg = 180.0 / std::numbers::pi;
  for (int y = 0; y < gt.rows; ++y) {
    const auto* e = est.ptr<cv::Vec2f>(y);
    const auto* g = gt.ptr<cv::Vec2f>(y);
    const uint8_t* a = agent.empty() ? nullptr : agent.ptr<uint8_t>(y);
    for (int x = 0; x < gt.cols; ++x) {
      const double u = e[x][0], v = e[x][1], ug = g[x][0], vg = g[x][1];
      const double epe = std::hypot(u - ug, v - vg);
      const double c =
          (u * ug + v * vg + 1.0) / std::sqrt((u * u + v * v + 1.0) * (ug * ug + vg * vg + 1.0));
      const double ae = std::acos(std::clamp(c, -1.0, 1.0)) * deg;
      epe_all += epe;
      ae_all += ae;
      ++n_all;
      if (a && a[x]) {
        epe_agent += epe;
        ae_agent += ae;
        ++n_agent;
      }
    }
  }
  ++frames;
}

void FlowErrors::merge(const FlowErrors& o) {
  epe_all += o.epe_all;
  ae_all += o.ae_all;
  epe_agent += o.epe_agent;
  ae_agent += o.ae_agent;
  n_all += o.n_all;
  n_agent += o.n_agent;
  frames += o.frames;
}

double mean_epe(const cv::Mat& est, const cv::Mat& gt) {
  FlowErrors e;
  e.add(est, gt, cv::Mat());
  return e.mean_epe_all();
}

}  // namespace laof::flow
