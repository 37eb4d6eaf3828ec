// Codebook use on hand-made index sets: a collapsed codebook reads as collapsed.
#include <gtest/gtest.h>

#include "methods/codebook_use.h"

namespace laof::methods {
namespace {

// 2 codebooks x 2 slots, 4 codes. Every window on the same codes: one latent, one code per
// slot, and every code but one per codebook dead (what the per-step vq_perp read as 4.0).
TEST(CodebookUse, ACollapsedCodebookReadsAsOneLatent) {
  std::vector<int> idx;
  for (int b = 0; b < 50; ++b) idx.insert(idx.end(), {0, 3, 2, 2});
  const CodebookUse u = codebook_use(idx, 50, 2, 2, 4);
  EXPECT_EQ(u.distinct_latents, 1);
  EXPECT_DOUBLE_EQ(u.codes_per_slot, 1.0);
  EXPECT_EQ(u.min_codes_per_slot, 1);
  EXPECT_EQ(u.dead_codes, 2 + 3);  // codebook 0 uses {0, 3}, codebook 1 uses {2}
}

TEST(CodebookUse, CountsByHand) {
  // 3 windows, 1 codebook x 2 slots, 3 codes.
  const std::vector<int> idx = {0, 1, 0, 2, 0, 1};
  const CodebookUse u = codebook_use(idx, 3, 1, 2, 3);
  EXPECT_EQ(u.distinct_latents, 2);         // (0,1) twice, (0,2)
  EXPECT_DOUBLE_EQ(u.codes_per_slot, 1.5);  // slot 0: {0}, slot 1: {1, 2}
  EXPECT_EQ(u.min_codes_per_slot, 1);
  EXPECT_EQ(u.dead_codes, 0);  // 0, 1 and 2 are all used somewhere
  EXPECT_THROW(codebook_use(idx, 4, 1, 2, 3), std::invalid_argument);     // size
  EXPECT_THROW(codebook_use({0, 3}, 1, 1, 2, 3), std::invalid_argument);  // code 3 of 3
}

}  // namespace
}  // namespace laof::methods
