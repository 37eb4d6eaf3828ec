// Estimators on a simple translating sprite: the oracle reproduces the ground truth, the diff
// signal is the exact absolute frame difference, and each real estimator's end-point error is
// below a stated bound.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>
#include <opencv2/imgproc.hpp>

#include "flow/eval.h"
#include "flow/synthetic.h"

namespace laof::flow {
namespace {

TEST(Estimators, FactoryKnowsEveryNameAndRejectsOthers) {
  for (const auto& n : estimator_names()) EXPECT_EQ(make_estimator(n)->name(), n);
  try {
    make_estimator("raft");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'raft'"), std::string::npos) << e.what();
  }
}

TEST(Estimators, OracleReproducesGroundTruth) {
  const auto tr = make_synthetic_trajectory({});
  auto est = make_estimator("oracle");
  for (int t = 0; t + 1 < tr.T; ++t) {
    const cv::Mat f = est->estimate({obs_view(tr, t), obs_view(tr, t + 1), gt_flow_view(tr, t)});
    EXPECT_EQ(cv::norm(f, gt_flow_view(tr, t), cv::NORM_INF), 0.0);
  }
  EXPECT_THROW(est->estimate({obs_view(tr, 0), obs_view(tr, 1), cv::Mat()}), std::invalid_argument);
  EvalResult r;
  evaluate_trajectory(*est, tr, 1, r);
  EXPECT_EQ(r.errors.mean_epe_all(), 0.0);
  EXPECT_EQ(r.errors.mean_ae_agent(), 0.0);
  EXPECT_GT(r.errors.n_agent, 0);
}

TEST(Estimators, DiffIsTheAbsoluteFrameDifference) {
  const auto tr = make_synthetic_trajectory({});
  auto est = make_estimator("diff");
  EXPECT_EQ(est->output(), Output::kRgb);
  const cv::Mat d = est->estimate({obs_view(tr, 0), obs_view(tr, 1), cv::Mat()});
  for (int y = 0; y < tr.H; ++y)
    for (int x = 0; x < tr.W; ++x)
      for (int c = 0; c < 3; ++c) {
        const int a = obs_view(tr, 0).at<cv::Vec3b>(y, x)[c];
        const int b = obs_view(tr, 1).at<cv::Vec3b>(y, x)[c];
        ASSERT_EQ(d.at<cv::Vec3b>(y, x)[c], std::abs(b - a));
      }
  // static background: black there
  const cv::Mat moving = (gt_flow_view(tr, 0).reshape(1, tr.H * tr.W).col(0) != 0) |
                         (gt_flow_view(tr, 0).reshape(1, tr.H * tr.W).col(1) != 0);
  EXPECT_GT(cv::countNonZero(moving), 0);
}

// A textured 12 px sprite moving by (2, 1) stored px per step over a textured static background,
// rendered at 4x (256 px) and estimated there, as the pipeline does. Errors pooled over 4
// seeds x 2 steps. The zero flow would score EPE_agent = sqrt(5) = 2.24 px.
// Bounds: about twice what was measured when they were set (dis-ultrafast 0.23, dis-fast 0.26,
// dis-medium 0.10, farneback 0.15, tvl1 0.40 agent px; all-pixel EPE <= 0.06).
TEST(Estimators, EndPointErrorOnTranslatingSpriteIsBounded) {
  const std::map<std::string, double> agent_bound{{"dis-ultrafast", 0.6},
                                                  {"dis-fast", 0.6},
                                                  {"dis-medium", 0.3},
                                                  {"farneback", 0.4},
                                                  {"tvl1", 0.8}};
  std::map<std::string, EvalResult> results;
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    SyntheticOptions o;
    o.seed = seed;
    o.T = 3;
    o.scale = 4;
    o.start = {20, 22};
    o.distractor = false;
    std::vector<cv::Mat> render;
    const auto tr = make_synthetic_trajectory(o, &render);
    for (const auto& n : real_estimator_names()) {
      auto est = make_estimator(n);
      EvalResult& r = results[n];
      r.estimator = n;
      r.scale = 4;
      evaluate_trajectory(*est, tr, 4, r, [&](int t) { return render[static_cast<size_t>(t)]; });
    }
  }
  std::vector<EvalResult> rows;
  for (const auto& n : real_estimator_names()) rows.push_back(results[n]);
  std::printf("%s", format_eval_table(rows).c_str());
  for (const auto& n : real_estimator_names()) {
    const EvalResult& r = results[n];
    EXPECT_EQ(r.compute_size, cv::Size(256, 256));
    EXPECT_LT(r.errors.mean_epe_agent(), agent_bound.at(n)) << n;
    EXPECT_LT(r.errors.mean_epe_all(), 0.15) << n;
  }
}

TEST(Estimators, DeterministicAcrossInstances) {
  SyntheticOptions o;
  o.scale = 2;
  std::vector<cv::Mat> render;
  const auto tr = make_synthetic_trajectory(o, &render);
  for (const auto& n : real_estimator_names()) {
    if (n == "tvl1") continue;  // slow; same single-threaded code path
    auto a = make_estimator(n), b = make_estimator(n);
    const cv::Mat fa = a->estimate({render[0], render[1], cv::Mat()});
    (void)b->estimate({render[2], render[3], cv::Mat()});  // a used instance
    const cv::Mat fb = b->estimate({render[0], render[1], cv::Mat()});
    EXPECT_EQ(cv::norm(fa, fb, cv::NORM_INF), 0.0) << n;
  }
}

}  // namespace
}  // namespace laof::flow
