#pragma once
// Object-centric masks: which pixels of o_t belong to the agent.
//
// A mask spec (the `--mask SPEC` of `laof flow extract`) is one of
//   "none"            global flow: the mask is all ones and mask_nums = -1 ("no mask applied")
//   "gt"              the environment's ground-truth agent mask (trajectory gt_mask at t);
//                     mask_nums = its number of 8-connected components
//   a colour prompt   e.g. "green", "purple", "orange-white", "green-frog", "orange-white hair"
//                     (optionally prefixed "colour:" or "color:"). The prompt is split into words
//                     at '-', ' ', ',', '+' and '/'; each word that names a colour (table below)
//                     adds that colour's HSV box; other words ("frog", "hair") are ignored, as
//                     the stand-in for LangSAM's nouns, but a prompt needs at least one colour.
//
// Colour-prompt segmentation of an RGB frame (stored size):
//   hsv = cvtColor(frame, RGB2HSV) (8 bit: H in [0,180), S, V in [0,255]);
//   raw = OR over the prompt's colours of (H, S, V) inside the colour's box;
//   the 8-connected components of raw with fewer than min_area pixels are dropped (noise);
//   mask = union of the remaining components (all detections OR-ed, as the paper),
//   mask_nums = their number (saturated at 127, the int8 maximum). No detection gives an
//   all-zero mask and mask_nums = 0.
//
// Colour boxes (H8 ranges; a box with h_lo > h_hi wraps around 180):
//   red     H [170,  5]  S >= 100  V >= 60         orange  H [  6, 20]  S >= 120  V >= 120
//   yellow  H [ 21, 34]  S >= 100  V >= 100        green   H [ 35, 85]  S >=  80  V >= 50
//   cyan    H [ 86,100]  S >=  80  V >= 50         blue    H [101,128]  S >=  80  V >= 50
//   purple  H [129,160]  S >=  60  V >= 50         pink    H [161,169]  S >=  60  V >= 80
//   white   S <= 40  V >= 200                      black   V <= 40
//   grey / gray  S <= 40  V in [60, 190]           brown   H [  6, 20]  S >= 80  V in [30,119]
// ("violet" and "magenta" are synonyms of purple; "orange-white" = orange OR white.)
// obs_sam = mask * obs_of, pixel by pixel on all three channels (apply_mask).
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace laof::flow {

struct HsvBox {
  int h_lo = 0, h_hi = 179;  // inclusive; h_lo > h_hi wraps (red)
  int s_lo = 0, s_hi = 255;
  int v_lo = 0, v_hi = 255;
  bool contains(int h, int s, int v) const;
};

struct NamedColour {
  std::string name;
  HsvBox box;
};
// The table above.
const std::vector<NamedColour>& named_colours();

struct MaskSpec {
  enum class Kind { kNone, kGroundTruth, kColour };
  Kind kind = Kind::kNone;
  std::string text;                  // the spec as given (recorded in file attributes)
  std::vector<std::string> colours;  // kColour: the colour words found, in prompt order
  std::vector<std::string> ignored;  // kColour: the non-colour words
  int min_area = 3;                  // kColour: components smaller than this are dropped
};

// Throws std::invalid_argument for an empty spec or a prompt without any colour word.
MaskSpec parse_mask_spec(const std::string& text, int min_area = 3);

struct MaskResult {
  cv::Mat mask;           // CV_8UC1, 0/1, frame size
  int8_t components = 0;  // mask_nums
};

// rgb: CV_8UC3 RGB frame o_t; gt_mask: CV_8UC1 (0 / nonzero) at the frame size, or empty.
// kGroundTruth without a gt_mask throws std::invalid_argument.
MaskResult compute_mask(const MaskSpec& spec, const cv::Mat& rgb, const cv::Mat& gt_mask);

// A colour mask segmented on a render-size frame (the paper ran its segmenter on the 512 px
// renders) and reduced to `stored` the way the environments reduce their ground-truth mask:
// a stored pixel is a hit when at least half of its block is (cv::INTER_AREA average of the
// render hits >= 0.5); then components are kept (min_area in stored pixels) and counted on
// the stored mask, as compute_mask does. Specs other than a colour prompt throw
// std::invalid_argument.
MaskResult compute_mask_render(const MaskSpec& spec, const cv::Mat& render_rgb, cv::Size stored);

// Number of 8-connected components of (mask != 0), saturated at 127.
int8_t count_components(const cv::Mat& mask);

// out = mask * rgb (mask 0/1 CV_8UC1, rgb CV_8UC3 of the same size).
cv::Mat apply_mask(const cv::Mat& rgb, const cv::Mat& mask);

}  // namespace laof::flow
