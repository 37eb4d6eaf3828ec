// Object-centric masks: prompts, colour segmentation of rendered frames against the ground
// truth mask, component counts, obs_sam = mask * obs_of.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "flow/mask.h"
#include "flow/pipeline.h"
#include "flow/synthetic.h"

namespace laof::flow {
namespace {

TEST(Masks, ParsesPrompts) {
  EXPECT_EQ(parse_mask_spec("none").kind, MaskSpec::Kind::kNone);
  EXPECT_EQ(parse_mask_spec("gt").kind, MaskSpec::Kind::kGroundTruth);
  const MaskSpec leaper = parse_mask_spec("orange-white hair");
  EXPECT_EQ(leaper.kind, MaskSpec::Kind::kColour);
  EXPECT_EQ(leaper.colours, (std::vector<std::string>{"orange", "white"}));
  EXPECT_EQ(leaper.ignored, (std::vector<std::string>{"hair"}));
  EXPECT_EQ(parse_mask_spec("colour:Green-Frog").colours, std::vector<std::string>{"green"});
  EXPECT_THROW(parse_mask_spec("frog"), std::invalid_argument);
  EXPECT_THROW(parse_mask_spec(""), std::invalid_argument);
  EXPECT_THROW(parse_mask_spec("green", 0), std::invalid_argument);
}

TEST(Masks, ColourPromptMatchesGroundTruthOnRenderedFrames) {
  for (int scale : {1, 4}) {
    SyntheticOptions o;
    o.scale = scale;
    o.seed = 7;
    const auto tr = make_synthetic_trajectory(o);
    const MaskSpec green = parse_mask_spec("green");
    for (int t = 0; t < tr.T; ++t) {
      const MaskResult m = compute_mask(green, obs_view(tr, t), cv::Mat());
      EXPECT_EQ(cv::norm(m.mask, gt_mask_view(tr, t), cv::NORM_L1), 0.0) << "t " << t;
      EXPECT_EQ(m.components, 1);
    }
  }
}

TEST(Masks, ComponentsAreCountedAndOred) {
  cv::Mat img(32, 32, CV_8UC3, cv::Scalar(128, 128, 128));      // grey: no colour of the prompt
  img(cv::Rect(2, 2, 4, 4)).setTo(cv::Scalar(40, 200, 70));     // green
  img(cv::Rect(20, 20, 5, 3)).setTo(cv::Scalar(40, 200, 70));   // green
  img(cv::Rect(10, 25, 3, 3)).setTo(cv::Scalar(245, 135, 25));  // orange
  img(cv::Rect(28, 2, 1, 2)).setTo(cv::Scalar(40, 200, 70));    // 2 px speck: below min_area
  const MaskResult g = compute_mask(parse_mask_spec("green"), img, cv::Mat());
  EXPECT_EQ(g.components, 2);
  EXPECT_EQ(cv::countNonZero(g.mask), 16 + 15);
  const MaskResult go = compute_mask(parse_mask_spec("green-orange"), img, cv::Mat());
  EXPECT_EQ(go.components, 3);
  EXPECT_EQ(cv::countNonZero(go.mask), 16 + 15 + 9);
  const MaskResult none = compute_mask(parse_mask_spec("purple"), img, cv::Mat());
  EXPECT_EQ(none.components, 0);  // empty detection: all-zero mask
  EXPECT_EQ(cv::countNonZero(none.mask), 0);
  const MaskResult all = compute_mask(parse_mask_spec("none"), img, cv::Mat());
  EXPECT_EQ(all.components, -1);
  EXPECT_EQ(cv::countNonZero(all.mask), 32 * 32);
}

TEST(Masks, GroundTruthMaskAndMissingOne) {
  const auto tr = make_synthetic_trajectory({});
  const MaskResult m = compute_mask(parse_mask_spec("gt"), obs_view(tr, 0), gt_mask_view(tr, 0));
  EXPECT_EQ(cv::norm(m.mask, gt_mask_view(tr, 0), cv::NORM_L1), 0.0);
  EXPECT_EQ(m.components, 1);
  EXPECT_THROW(compute_mask(parse_mask_spec("gt"), obs_view(tr, 0), cv::Mat()),
               std::invalid_argument);
}

TEST(Masks, ObsSamIsMaskTimesObsOf) {
  const auto tr = make_synthetic_trajectory({});
  FlowSettings s;
  s.estimator = "oracle";
  s.mask = "green";
  FlowPipeline p(s);
  const TrajectoryFlow f = p.run(tr);
  const size_t hw = static_cast<size_t>(tr.H * tr.W);
  for (int t = 0; t < tr.T; ++t) {
    EXPECT_EQ(f.mask_nums[static_cast<size_t>(t)], 1);
    for (size_t i = 0; i < hw; ++i)
      for (size_t c = 0; c < 3; ++c) {
        const size_t k = (static_cast<size_t>(t) * hw + i) * 3 + c;
        ASSERT_EQ(f.obs_sam[k], tr.gt_mask[static_cast<size_t>(t) * hw + i] ? f.obs_of[k] : 0);
      }
  }
  // the last frame has no successor: black
  for (size_t k = (static_cast<size_t>(tr.T) - 1) * hw * 3; k < f.obs_of.size(); ++k)
    ASSERT_EQ(f.obs_of[k], 0);
}

// compute_mask_render as first written: inRange per colour box, OR, the float INTER_AREA
// reduction, >= 0.5, then the components; the block-count path must equal it exactly.
MaskResult area_resize_render_mask(const MaskSpec& spec, const cv::Mat& rgb, cv::Size stored) {
  cv::Mat hsv, hits(rgb.size(), CV_8UC1, cv::Scalar(0)), one;
  cv::cvtColor(rgb, hsv, cv::COLOR_RGB2HSV);
  for (const std::string& w : spec.colours) {
    HsvBox b;
    for (const NamedColour& c : named_colours())
      if (c.name == w) b = c.box;
    auto add = [&](int lo, int hi) {
      cv::inRange(hsv, cv::Scalar(lo, b.s_lo, b.v_lo), cv::Scalar(hi, b.s_hi, b.v_hi), one);
      hits |= one;
    };
    if (b.h_lo <= b.h_hi) {
      add(b.h_lo, b.h_hi);
    } else {
      add(b.h_lo, 179);
      add(0, b.h_hi);
    }
  }
  cv::Mat f, frac, labels, stats, centroids;
  hits.convertTo(f, CV_32F, 1.0 / 255.0);
  cv::resize(f, frac, stored, 0, 0, cv::INTER_AREA);
  const cv::Mat bin = frac >= 0.5f;
  const int n = cv::connectedComponentsWithStats(bin, labels, stats, centroids, 8, CV_32S);
  MaskResult r;
  r.mask = cv::Mat(stored, CV_8UC1, cv::Scalar(0));
  int kept = 0;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) < spec.min_area) continue;
    ++kept;
    r.mask.setTo(1, labels == i);
  }
  r.components = static_cast<int8_t>(std::min(kept, 127));
  return r;
}

TEST(Masks, RenderMasksByBlockCountsEqualTheAreaResize) {
  cv::RNG rng(7);
  int checked = 0;
  for (const char* prompt : {"green", "orange-white", "red", "purple pink black grey blue"}) {
    const MaskSpec spec = parse_mask_spec(prompt);
    for (int k : {2, 3, 4, 8}) {  // 3: not a power of two, the general path
      for (int img = 0; img < 6; ++img) {
        const cv::Size stored(32, 24);
        cv::Mat rgb(stored.height * k, stored.width * k, CV_8UC3);
        if (img % 2 == 0) {
          rng.fill(rgb, cv::RNG::UNIFORM, 0, 256);  // noise: every box edge somewhere
        } else {  // blobs of random colours, several pixels wide, so blocks are partly covered
          rgb.setTo(cv::Scalar(20, 20, 20));
          for (int b = 0; b < 40; ++b) {
            const cv::Point c(rng.uniform(0, rgb.cols), rng.uniform(0, rgb.rows));
            const cv::Scalar col(rng.uniform(0, 256), rng.uniform(0, 256), rng.uniform(0, 256));
            cv::circle(rgb, c, rng.uniform(1, 3 * k), col, -1);
          }
        }
        const MaskResult got = compute_mask_render(spec, rgb, stored);
        const MaskResult want = area_resize_render_mask(spec, rgb, stored);
        ASSERT_EQ(cv::countNonZero(got.mask != want.mask), 0) << prompt << " k " << k;
        ASSERT_EQ(got.components, want.components) << prompt << " k " << k;
        checked += cv::countNonZero(want.mask) > 0;
      }
    }
  }
  EXPECT_GT(checked, 30);  // most cases found something
}

}  // namespace
}  // namespace laof::flow
