// nn/kernels/flops.h: the FLOPs each kernel adds equal the formulas of its header, by hand.
#include <gtest/gtest.h>

#include <vector>

#include "nn/graph.h"
#include "nn/kernels/conv.h"
#include "nn/kernels/flops.h"
#include "nn/ops/linear.h"

namespace laof::nn {
namespace {

TEST(Flops, ConvolutionsCountTheirMultiplyAddsPassByPass) {
  using kernels::Conv2dGeom;
  const Conv2dGeom g{2, 3, 5, 5, 4, 3, 1, 1};  // n c_in h w | c_out k stride pad; out 5x5
  std::vector<float> x(2 * 3 * 25, 0.5f), w(4 * 3 * 9, 0.25f), y(2 * 4 * 25), dx(x.size()),
      dw(w.size()), db(4);
  const uint64_t pass = 2ull * 2 * 4 * 5 * 5 * 3 * 9;  // 10,800
  kernels::reset_flops();
  kernels::conv2d_forward(g, x.data(), w.data(), nullptr, y.data());
  EXPECT_EQ(kernels::flops_counted(), pass);
  kernels::reset_flops();
  kernels::conv2d_backward(g, x.data(), w.data(), y.data(), dx.data(), dw.data(), db.data());
  EXPECT_EQ(kernels::flops_counted(), 2 * pass);  // dx and dw; the bias is not counted
  kernels::reset_flops();
  kernels::conv2d_backward(g, x.data(), w.data(), y.data(), nullptr, dw.data(), nullptr);
  EXPECT_EQ(kernels::flops_counted(), pass);

  // 2x2 transposed: 8 n c_in c_out h w.
  std::vector<float> ty(2 * 4 * 100), tw(3 * 4 * 4);
  kernels::reset_flops();
  kernels::conv_transpose2x2_forward(2, 3, 5, 5, 4, x.data(), tw.data(), nullptr, ty.data());
  EXPECT_EQ(kernels::flops_counted(), 8ull * 2 * 3 * 4 * 25);

  // Broadcast: 1 image channel + 2 latent channels (c_in 3). The image part as a dense pass
  // over 1 channel, the latent part as computed: 2 n c_out c_z k k + n c_out oh ow.
  std::vector<float> z(2 * 2, 0.1f);
  kernels::reset_flops();
  kernels::conv2d_broadcast_forward(g, 1, x.data(), z.data(), w.data(), nullptr, y.data());
  const uint64_t img = 2ull * 2 * 4 * 25 * 1 * 9, lat = 2ull * 2 * 4 * 2 * 9 + 2ull * 4 * 25;
  EXPECT_EQ(kernels::flops_counted(), img + lat);
  EXPECT_LT(img + lat, pass);  // the shortcut is cheaper than the dense conv it replaces
  std::vector<float> dz(z.size());
  kernels::reset_flops();
  kernels::conv2d_broadcast_backward(g, 1, x.data(), z.data(), w.data(), y.data(), dx.data(),
                                     dz.data(), dw.data(), nullptr);
  EXPECT_EQ(kernels::flops_counted(),
            2 * img + 2ull * 2 * 2 * 4 * 2 * 9 + 2ull * 4 * 25);  // dx, dw; dz, dw_z; G sums
}

TEST(Flops, LinearCountsForwardAndEachRequestedGradient) {
  ParamStore store;
  std::vector<float> none;
  Graph g(store, none.data(), nullptr, none.data(), nullptr, Mode::kTrain);
  Var x = g.leaf(Tensor::full({3, 5}, 0.5f));
  Var w = g.leaf(Tensor::full({7, 5}, 0.25f));
  kernels::reset_flops();
  Var y = linear(g, x, w, Var{});
  EXPECT_EQ(kernels::flops_counted(), 2ull * 3 * 5 * 7);
  g.backward(y, Tensor::full({3, 7}, 1.f));
  EXPECT_EQ(kernels::flops_counted(), 3 * 2ull * 3 * 5 * 7);  // + dx + dw
}

}  // namespace
}  // namespace laof::nn
