// The storage accounting of nn/tensor.h (nn::storage_bytes), which the benchmark reports as a
// step's tensor peak: live bytes follow allocation and release, the peak keeps the most.
#include <gtest/gtest.h>

#include "nn/tensor.h"

namespace laof::nn {
namespace {

TEST(TensorStorage, LiveAndPeakFollowAllocationAndRelease) {
  reset_storage_peak();
  const StorageBytes before = storage_bytes();
  EXPECT_EQ(before.peak, before.live);
  constexpr int64_t kBytes = 1 << 20;  // a multiple of 64: counted exactly
  {
    Tensor a = Tensor::zeros({1, static_cast<int>(kBytes / 4)});
    Tensor view = a.reshaped({static_cast<int>(kBytes / 4)});  // shares a's storage
    EXPECT_EQ(storage_bytes().live, before.live + kBytes);
    {
      Tensor b = Tensor::empty({static_cast<int>(kBytes / 4)});
      EXPECT_EQ(storage_bytes().live, before.live + 2 * kBytes);
    }
    EXPECT_EQ(storage_bytes().live, before.live + kBytes);
  }
  const StorageBytes after = storage_bytes();
  EXPECT_EQ(after.live, before.live);
  EXPECT_EQ(after.peak, before.live + 2 * kBytes);
  reset_storage_peak();
  EXPECT_EQ(storage_bytes().peak, before.live);
}

TEST(TensorStorage, ViewsAreNotCounted) {
  const int64_t live = storage_bytes().live;
  float data[16] = {};
  Tensor v = Tensor::view(data, {16});
  EXPECT_EQ(storage_bytes().live, live);
}

}  // namespace
}  // namespace laof::nn
