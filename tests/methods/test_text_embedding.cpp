// The frozen text encoder of instructions (issue 18, methods/text_embedding.h): a bag of fixed
// random word vectors. Its stated properties, each checked.
#include <gtest/gtest.h>

#include <cmath>

#include "methods/text_embedding.h"

namespace laof::methods {
namespace {

double dot(const std::vector<float>& a, const std::vector<float>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += static_cast<double>(a[i]) * b[i];
  return s;
}

TEST(TextEmbedding, ABagOfFixedWordVectors) {
  EXPECT_EQ(instruction_words("Reach the RED circle, then push-it!"),
            (std::vector<std::string>{"reach", "the", "red", "circle", "then", "push", "it"}));
  const int D = 256;
  const std::vector<float> a = text_embedding("reach the red circle", D);
  EXPECT_EQ(a, text_embedding("reach the red circle", D)) << "not deterministic";
  EXPECT_EQ(a, text_embedding("the circle: RED, reach", D)) << "order or case matters";
  // One word: D values N(0, 1/D), so a norm near 1.
  const std::vector<float> w = text_embedding("red", D);
  EXPECT_NEAR(std::sqrt(dot(w, w)), 1.0, 0.15);
  // Shared words correlate; different words are nearly orthogonal at this width.
  const std::vector<float> b = text_embedding("reach the blue circle", D);
  const std::vector<float> c = text_embedding("push square", D);
  const double ab = dot(a, b) / std::sqrt(dot(a, a) * dot(b, b));
  const double ac = dot(a, c) / std::sqrt(dot(a, a) * dot(c, c));
  EXPECT_GT(ab, 0.5);  // 3 of 4 words shared
  EXPECT_LT(std::fabs(ac), 0.25);
  EXPECT_EQ(text_embedding("...", 4), std::vector<float>(4, 0.f));  // no words
  // The table and its rows: -1 and out-of-range ids read zeros.
  const nn::Tensor t = text_table({"push square", "reach the red circle"}, D);
  ASSERT_EQ(t.shape(), (nn::Shape{2, D}));
  const nn::Tensor r = text_rows(t, {1, -1, 7});
  for (int d = 0; d < D; ++d) {
    EXPECT_EQ(r[d], a[static_cast<size_t>(d)]);
    EXPECT_EQ(r[D + d], 0.f);
    EXPECT_EQ(r[2 * D + d], 0.f);
  }
  EXPECT_THROW(text_embedding("x", 0), std::invalid_argument);
}

}  // namespace
}  // namespace laof::methods
