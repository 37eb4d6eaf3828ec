// im2col / col2im_add (nn/kernels/conv_detail.h) against plain loops written here, bit for bit:
// the vectorised paths for narrow rows and whole-row vectors must copy the same values, and
// add into dx in the same (c, u, v) order, as the scalar loops on every geometry.
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "nn/kernels/conv_detail.h"

namespace laof::nn::kernels::detail {
namespace {

TEST(Im2colReference, EveryGeometryBitForBit) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> d(-1.f, 1.f);
  int checked = 0;
  for (int k : {1, 2, 3, 5})
    for (int pad = 0; pad < k; ++pad)
      for (int stride : {1, 2})
        for (int h : {1, 2, 3, 4, 5, 8, 9, 16, 17})
          for (int w : {1, 2, 4, 7, 8, 16, 18}) {
            const Conv2dGeom g{1, 3, h, w, 1, k, stride, pad};
            const int OH = g.out_h(), OW = g.out_w();
            if (OH <= 0 || OW <= 0) continue;
            const long P = static_cast<long>(OH) * OW, K = 3L * k * k, ld = P + 5;
            std::vector<float> x(static_cast<size_t>(3 * h * w));
            for (float& v : x) v = d(rng);
            // im2col: a copy (0 outside the image).
            std::vector<float> col(static_cast<size_t>(K * ld), 7.f), ref(col);
            im2col(x.data(), g, OH, OW, col.data(), ld);
            for (int c = 0; c < 3; ++c)
              for (int u = 0; u < k; ++u)
                for (int v = 0; v < k; ++v)
                  for (int i = 0; i < OH; ++i)
                    for (int j = 0; j < OW; ++j) {
                      const int r = i * stride + u - pad, q = j * stride + v - pad;
                      ref[static_cast<size_t>(((c * k + u) * k + v) * ld + i * OW + j)] =
                          r >= 0 && r < h && q >= 0 && q < w
                              ? x[static_cast<size_t>((c * h + r) * w + q)]
                              : 0.f;
                    }
            const std::string where = "k" + std::to_string(k) + " p" + std::to_string(pad) + " s" +
                                      std::to_string(stride) + " " + std::to_string(h) + "x" +
                                      std::to_string(w);
            ASSERT_EQ(0, std::memcmp(col.data(), ref.data(), col.size() * sizeof(float))) << where;
            // col2im_add: dx += in the order c, u, v, i, j.
            for (float& v : col) v = d(rng);
            std::vector<float> dx(x.size()), dref;
            for (float& v : dx) v = d(rng);
            dref = dx;
            col2im_add(col.data(), ld, g, OH, OW, dx.data());
            for (int c = 0; c < 3; ++c)
              for (int u = 0; u < k; ++u)
                for (int v = 0; v < k; ++v)
                  for (int i = 0; i < OH; ++i)
                    for (int j = 0; j < OW; ++j) {
                      const int r = i * stride + u - pad, q = j * stride + v - pad;
                      if (r >= 0 && r < h && q >= 0 && q < w)
                        dref[static_cast<size_t>((c * h + r) * w + q)] +=
                            col[static_cast<size_t>(((c * k + u) * k + v) * ld + i * OW + j)];
                    }
            ASSERT_EQ(0, std::memcmp(dx.data(), dref.data(), dx.size() * sizeof(float))) << where;
            ++checked;
          }
  EXPECT_GT(checked, 500);
}

}  // namespace
}  // namespace laof::nn::kernels::detail
