#include "flow/strip.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "flow/flow_rgb.h"
#include "io/atomic_file.h"

namespace laof::flow {

cv::Mat compose_strip(const std::vector<StripRow>& rows, int zoom) {
  if (rows.empty() || rows[0].tiles.empty())
    throw std::invalid_argument("compose_strip: nothing to draw");
  if (zoom < 1) throw std::invalid_argument("compose_strip: zoom must be >= 1");
  const cv::Size tile = rows[0].tiles[0].size();
  size_t cols = 0;
  for (const auto& r : rows) {
    cols = std::max(cols, r.tiles.size());
    for (const auto& t : r.tiles)
      if (t.size() != tile || t.type() != CV_8UC3)
        throw std::invalid_argument("compose_strip: tiles must be CV_8UC3 of one size");
  }
  const int gap = 2, label_w = 90, tw = tile.width * zoom, th = tile.height * zoom;
  const int W = label_w + static_cast<int>(cols) * (tw + gap) + gap;
  const int H = static_cast<int>(rows.size()) * (th + gap) + gap;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(96, 96, 96));
  for (size_t r = 0; r < rows.size(); ++r) {
    const int y = gap + static_cast<int>(r) * (th + gap);
    img(cv::Rect(0, y, label_w, th)).setTo(cv::Scalar(24, 24, 24));
    cv::putText(img, rows[r].label, cv::Point(6, y + th / 2 + 5), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(235, 235, 235), 1, cv::LINE_AA);
    for (size_t c = 0; c < rows[r].tiles.size(); ++c) {
      cv::Mat big;
      cv::resize(rows[r].tiles[c], big, cv::Size(tw, th), 0, 0, cv::INTER_NEAREST);
      big.copyTo(img(cv::Rect(label_w + gap + static_cast<int>(c) * (tw + gap), y, tw, th)));
    }
  }
  return img;
}

std::vector<StripRow> trajectory_rows(const data::Trajectory& tr, const TrajectoryFlow& flow,
                                      int t0, int n, double sigma) {
  check_trajectory_shapes(tr);
  const size_t frame = static_cast<size_t>(tr.H) * static_cast<size_t>(tr.W) * 3;
  if (flow.obs_of.size() != static_cast<size_t>(tr.T) * frame ||
      flow.obs_sam.size() != flow.obs_of.size())
    throw std::invalid_argument("trajectory_rows: flow outputs do not match the trajectory");
  t0 = std::clamp(t0, 0, tr.T - 1);
  const int t1 = std::min(tr.T, t0 + std::max(1, n));
  auto rgb_view = [&](const std::vector<uint8_t>& v, int t) {
    return cv::Mat(tr.H, tr.W, CV_8UC3,
                   const_cast<uint8_t*>(v.data() + static_cast<size_t>(t) * frame));
  };
  std::vector<StripRow> rows{{"frame", {}}, {"flow", {}}, {"masked", {}}};
  if (!tr.gt_flow.empty()) rows.push_back({"gt flow", {}});
  if (!tr.gt_mask.empty()) rows.push_back({"gt mask", {}});
  for (int t = t0; t < t1; ++t) {
    size_t r = 0;
    rows[r++].tiles.push_back(obs_view(tr, t).clone());
    rows[r++].tiles.push_back(rgb_view(flow.obs_of, t).clone());
    rows[r++].tiles.push_back(rgb_view(flow.obs_sam, t).clone());
    if (!tr.gt_flow.empty()) rows[r++].tiles.push_back(flow_to_rgb(gt_flow_view(tr, t), sigma));
    if (!tr.gt_mask.empty()) {
      cv::Mat m = gt_mask_view(tr, t) != 0, m3;
      cv::cvtColor(m, m3, cv::COLOR_GRAY2RGB);
      rows[r++].tiles.push_back(m3);
    }
  }
  return rows;
}

void write_png(const cv::Mat& rgb, const std::string& path) {
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  const std::string tmp = io::temp_path_for(path) + ".png";  // the extension picks the encoder
  bool ok = false;
  try {
    ok = cv::imwrite(tmp, bgr);
  } catch (const cv::Exception& e) {
    std::filesystem::remove(tmp);
    throw std::runtime_error("cannot write PNG '" + path + "': " + e.what());
  }
  if (!ok) {
    std::filesystem::remove(tmp);
    throw std::runtime_error("cannot write PNG '" + path + "'");
  }
  io::publish_file(tmp, path);
}

}  // namespace laof::flow
