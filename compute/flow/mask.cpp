#include "flow/mask.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace laof::flow {

bool HsvBox::contains(int h, int s, int v) const {
  const bool hue = h_lo <= h_hi ? (h >= h_lo && h <= h_hi) : (h >= h_lo || h <= h_hi);
  return hue && s >= s_lo && s <= s_hi && v >= v_lo && v <= v_hi;
}

const std::vector<NamedColour>& named_colours() {
  static const std::vector<NamedColour> table{
      {"red", {170, 5, 100, 255, 60, 255}},      {"orange", {6, 20, 120, 255, 120, 255}},
      {"yellow", {21, 34, 100, 255, 100, 255}},  {"green", {35, 85, 80, 255, 50, 255}},
      {"cyan", {86, 100, 80, 255, 50, 255}},     {"blue", {101, 128, 80, 255, 50, 255}},
      {"purple", {129, 160, 60, 255, 50, 255}},  {"violet", {129, 160, 60, 255, 50, 255}},
      {"magenta", {129, 160, 60, 255, 50, 255}}, {"pink", {161, 169, 60, 255, 80, 255}},
      {"white", {0, 179, 0, 40, 200, 255}},      {"black", {0, 179, 0, 255, 0, 40}},
      {"grey", {0, 179, 0, 40, 60, 190}},        {"gray", {0, 179, 0, 40, 60, 190}},
      {"brown", {6, 20, 80, 255, 30, 119}},
  };
  return table;
}

namespace {
const HsvBox* find_colour(const std::string& word) {
  for (const auto& c : named_colours())
    if (c.name == word) return &c.box;
  return nullptr;
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}
}  // namespace

MaskSpec parse_mask_spec(const std::string& text, int min_area) {
  MaskSpec spec;
  spec.text = text;
  spec.min_area = min_area;
  if (min_area < 1) throw std::invalid_argument("mask: min_area must be >= 1");
  const std::string t = lower(text);
  if (t.empty()) throw std::invalid_argument("mask spec is empty (none | gt | colour prompt)");
  if (t == "none") return spec;
  if (t == "gt") {
    spec.kind = MaskSpec::Kind::kGroundTruth;
    return spec;
  }
  spec.kind = MaskSpec::Kind::kColour;
  std::string prompt = t;
  for (const char* prefix : {"colour:", "color:"})
    if (prompt.rfind(prefix, 0) == 0) prompt = prompt.substr(std::string(prefix).size());
  std::string word;
  auto flush = [&] {
    if (word.empty()) return;
    if (find_colour(word)) {
      if (std::find(spec.colours.begin(), spec.colours.end(), word) == spec.colours.end())
        spec.colours.push_back(word);
    } else {
      spec.ignored.push_back(word);
    }
    word.clear();
  };
  for (char c : prompt) {
    if (c == '-' || c == ' ' || c == ',' || c == '+' || c == '/')
      flush();
    else
      word += c;
  }
  flush();
  if (spec.colours.empty()) {
    std::string known;
    for (const auto& c : named_colours()) known += (known.empty() ? "" : ", ") + c.name;
    throw std::invalid_argument("mask prompt '" + text + "' names no colour (known: " + known +
                                "; or none | gt)");
  }
  return spec;
}

int8_t count_components(const cv::Mat& mask) {
  cv::Mat bin = mask != 0, labels;
  const int n = cv::connectedComponents(bin, labels, 8, CV_32S) - 1;  // minus background
  return static_cast<int8_t>(std::min(n, 127));
}

namespace {

// 255 where the pixel's 8-bit HSV lies in one of the prompt's colour boxes, else 0.
cv::Mat colour_hits(const MaskSpec& spec, const cv::Mat& rgb) {
  cv::Mat hsv, hits(rgb.size(), CV_8UC1, cv::Scalar(0)), one;
  cv::cvtColor(rgb, hsv, cv::COLOR_RGB2HSV);
  for (const auto& w : spec.colours) {
    const HsvBox* found = find_colour(w);
    if (found == nullptr) throw std::invalid_argument("mask: unknown colour '" + w + "'");
    const HsvBox b = *found;
    auto add = [&](int h_lo, int h_hi) {
      cv::inRange(hsv, cv::Scalar(h_lo, b.s_lo, b.v_lo), cv::Scalar(h_hi, b.s_hi, b.v_hi), one);
      hits |= one;
    };
    if (b.h_lo <= b.h_hi) {
      add(b.h_lo, b.h_hi);
    } else {  // wraps around 180 (red)
      add(b.h_lo, 179);
      add(0, b.h_hi);
    }
  }
  return hits;
}

// The 8-connected components of (hits != 0) with at least min_area pixels, as a 0/1 mask,
// and their number (saturated at 127).
MaskResult keep_components(const cv::Mat& hits, int min_area) {
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(hits != 0, labels, stats, centroids, 8, CV_32S);
  std::vector<uint8_t> keep(static_cast<size_t>(n), 0);
  int kept = 0;
  for (int i = 1; i < n; ++i)
    if (stats.at<int>(i, cv::CC_STAT_AREA) >= min_area) {
      keep[static_cast<size_t>(i)] = 1;
      ++kept;
    }
  MaskResult r;
  r.mask = cv::Mat(hits.size(), CV_8UC1);
  for (int y = 0; y < labels.rows; ++y) {
    const int* l = labels.ptr<int>(y);
    auto* o = r.mask.ptr<uint8_t>(y);
    for (int x = 0; x < labels.cols; ++x) o[x] = keep[static_cast<size_t>(l[x])];
  }
  r.components = static_cast<int8_t>(std::min(kept, 127));
  return r;
}

}  // namespace

MaskResult compute_mask(const MaskSpec& spec, const cv::Mat& rgb, const cv::Mat& gt_mask) {
  if (rgb.type() != CV_8UC3) throw std::invalid_argument("compute_mask: frame must be CV_8UC3");
  MaskResult r;
  switch (spec.kind) {
    case MaskSpec::Kind::kNone:
      r.mask = cv::Mat(rgb.size(), CV_8UC1, cv::Scalar(1));
      r.components = -1;
      return r;
    case MaskSpec::Kind::kGroundTruth: {
      if (gt_mask.empty())
        throw std::invalid_argument("mask 'gt': the trajectory has no gt_mask (ground truth)");
      if (gt_mask.type() != CV_8UC1 || gt_mask.size() != rgb.size())
        throw std::invalid_argument("mask 'gt': gt_mask must be CV_8UC1 at the frame size");
      r.mask = cv::Mat(gt_mask != 0) / 255;
      r.components = count_components(r.mask);
      return r;
    }
    case MaskSpec::Kind::kColour:
      break;
  }
  return keep_components(colour_hits(spec, rgb), spec.min_area);
}

namespace {

// The stored-size hits of compute_mask_render when the render is k x k stored pixels with k a
// power of two (2 .. 16), in one pass: a render pixel is a hit when its HSV lies in one of the
// prompt's boxes (per channel tables of box bits; the same inclusive bounds and red's wrap as
// inRange in colour_hits), and a stored pixel when at least half of its k x k block is. The
// general path's INTER_AREA average over an integer block is sum / k^2 with an exact sum of
// ones and an exact 1/k^2 (k a power of two), so "average >= 0.5" is "2 * count >= k^2".
cv::Mat block_hits(const MaskSpec& spec, const cv::Mat& rgb, cv::Size stored, int k) {
  uint32_t bh[256] = {}, bs[256] = {}, bv[256] = {};
  uint32_t bit = 1;
  for (const auto& w : spec.colours) {
    const HsvBox* found = find_colour(w);
    if (found == nullptr) throw std::invalid_argument("mask: unknown colour '" + w + "'");
    if (bit == 0) throw std::invalid_argument("mask: more than 32 colours in one prompt");
    const HsvBox b = *found;
    for (int h = 0; h < 256; ++h) {
      const bool in_h = b.h_lo <= b.h_hi ? (h >= b.h_lo && h <= b.h_hi)
                                         : ((h >= b.h_lo && h <= 179) || (h >= 0 && h <= b.h_hi));
      if (in_h) bh[h] |= bit;
      if (h >= b.s_lo && h <= b.s_hi) bs[h] |= bit;
      if (h >= b.v_lo && h <= b.v_hi) bv[h] |= bit;
    }
    bit <<= 1;
  }
  cv::Mat hsv;
  cv::cvtColor(rgb, hsv, cv::COLOR_RGB2HSV);
  std::vector<int> count(static_cast<size_t>(stored.width) * stored.height, 0);
  for (int y = 0; y < hsv.rows; ++y) {
    const uint8_t* p = hsv.ptr<uint8_t>(y);
    int* c = count.data() + static_cast<size_t>(y / k) * stored.width;
    for (int bx = 0; bx < stored.width; ++bx) {
      int n = 0;
      for (int j = 0; j < k; ++j, p += 3) n += (bh[p[0]] & bs[p[1]] & bv[p[2]]) != 0 ? 1 : 0;
      c[bx] += n;
    }
  }
  cv::Mat out(stored, CV_8UC1);
  for (int y = 0; y < stored.height; ++y) {
    auto* o = out.ptr<uint8_t>(y);
    const int* c = count.data() + static_cast<size_t>(y) * stored.width;
    for (int x = 0; x < stored.width; ++x) o[x] = 2 * c[x] >= k * k ? 255 : 0;
  }
  return out;
}

}  // namespace

MaskResult compute_mask_render(const MaskSpec& spec, const cv::Mat& render_rgb, cv::Size stored) {
  if (spec.kind != MaskSpec::Kind::kColour)
    throw std::invalid_argument("compute_mask_render: only colour prompts");
  if (render_rgb.type() != CV_8UC3)
    throw std::invalid_argument("compute_mask_render: frame must be CV_8UC3");
  if (render_rgb.size() == stored) return compute_mask(spec, render_rgb, cv::Mat());
  const int k = stored.width > 0 ? render_rgb.cols / stored.width : 0;
  if (k >= 2 && k <= 16 && (k & (k - 1)) == 0 && render_rgb.cols == k * stored.width &&
      render_rgb.rows == k * stored.height)
    return keep_components(block_hits(spec, render_rgb, stored, k), spec.min_area);
  cv::Mat hits, frac;
  colour_hits(spec, render_rgb).convertTo(hits, CV_32F, 1.0 / 255.0);
  cv::resize(hits, frac, stored, 0, 0, cv::INTER_AREA);
  return keep_components(frac >= 0.5f, spec.min_area);
}

cv::Mat apply_mask(const cv::Mat& rgb, const cv::Mat& mask) {
  if (rgb.type() != CV_8UC3 || mask.type() != CV_8UC1 || rgb.size() != mask.size())
    throw std::invalid_argument("apply_mask: need CV_8UC3 image and CV_8UC1 mask of one size");
  cv::Mat out(rgb.size(), CV_8UC3);
  for (int y = 0; y < rgb.rows; ++y) {
    const auto* p = rgb.ptr<cv::Vec3b>(y);
    const auto* m = mask.ptr<uint8_t>(y);
    auto* o = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < rgb.cols; ++x) o[x] = m[x] ? p[x] : cv::Vec3b(0, 0, 0);
  }
  return out;
}

}  // namespace laof::flow
