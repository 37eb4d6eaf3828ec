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

}  // namespace
}  // namespace laof::flow
