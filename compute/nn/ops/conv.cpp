#include "nn/ops/conv.h"

#include <stdexcept>

#include "nn/kernels/conv.h"

namespace laof::nn {
namespace {
const float* bias_ptr(const Graph& g, Var b, int c_out) {
  if (!b.valid()) return nullptr;
  check_shape(g.value(b), {c_out}, "conv bias");
  return g.value(b).data();
}
float* grad_ptr(Graph& g, Var v) {
  return v.valid() && g.requires_grad(v) ? g.grad(v).data() : nullptr;
}
}  // namespace

Var conv2d(Graph& g, Var x, Var w, Var b, int stride, int pad) {
  const Tensor& xv = g.value(x);
  const Tensor& wv = g.value(w);
  if (xv.rank() != 4 || wv.rank() != 4 || wv.dim(1) != xv.dim(1) || wv.dim(2) != wv.dim(3))
    throw std::invalid_argument("conv2d: x " + to_string(xv.shape()) + " and w " +
                                to_string(wv.shape()) + " do not fit ([N,C,H,W], [O,C,k,k])");
  kernels::Conv2dGeom geo{xv.dim(0), xv.dim(1), xv.dim(2), xv.dim(3),
                          wv.dim(0), wv.dim(2), stride,    pad};
  if (stride <= 0 || pad < 0 || geo.out_h() <= 0 || geo.out_w() <= 0)
    throw std::invalid_argument("conv2d: bad stride/pad for input " + to_string(xv.shape()));
  Tensor y = Tensor::empty({geo.n, geo.c_out, geo.out_h(), geo.out_w()});
  kernels::conv2d_forward(geo, xv.data(), wv.data(), bias_ptr(g, b, geo.c_out), y.data());
  return g.record(
      std::move(y), g.any_requires_grad({x, w, b}), [x, w, b, geo](Graph& gr, Var self) {
        bool fresh = false;  // a new dx is written by the kernel without a zero-fill
        float* dx = gr.requires_grad(x) ? gr.grad_to_add(x, &fresh).data() : nullptr;
        kernels::conv2d_backward(geo, gr.value(x).data(), gr.value(w).data(), gr.grad(self).data(),
                                 dx, grad_ptr(gr, w), grad_ptr(gr, b), fresh);
      });
}

Var conv_transpose2x2(Graph& g, Var x, Var w, Var b) {
  const Tensor& xv = g.value(x);
  const Tensor& wv = g.value(w);
  if (xv.rank() != 4 || wv.rank() != 4 || wv.dim(0) != xv.dim(1) || wv.dim(2) != 2 ||
      wv.dim(3) != 2)
    throw std::invalid_argument("conv_transpose2x2: x " + to_string(xv.shape()) + " and w " +
                                to_string(wv.shape()) + " do not fit ([N,C,H,W], [C,O,2,2])");
  const int n = xv.dim(0), c = xv.dim(1), h = xv.dim(2), wd = xv.dim(3), o = wv.dim(1);
  Tensor y = Tensor::empty({n, o, 2 * h, 2 * wd});
  kernels::conv_transpose2x2_forward(n, c, h, wd, o, xv.data(), wv.data(), bias_ptr(g, b, o),
                                     y.data());
  return g.record(
      std::move(y), g.any_requires_grad({x, w, b}), [x, w, b, n, c, h, wd, o](Graph& gr, Var self) {
        kernels::conv_transpose2x2_backward(n, c, h, wd, o, gr.value(x).data(), gr.value(w).data(),
                                            gr.grad(self).data(), grad_ptr(gr, x), grad_ptr(gr, w),
                                            grad_ptr(gr, b));
      });
}

Var conv2d_broadcast(Graph& g, Var x_img, Var z, Var w, Var b, int height, int width, int stride,
                     int pad) {
  const Tensor& zv = g.value(z);
  const Tensor& wv = g.value(w);
  if (zv.rank() != 2 || wv.rank() != 4 || wv.dim(2) != wv.dim(3))
    throw std::invalid_argument("conv2d_broadcast: z " + to_string(zv.shape()) + ", w " +
                                to_string(wv.shape()));
  const int n = zv.dim(0);
  int c_img = 0;
  if (x_img.valid()) {
    const Tensor& xv = g.value(x_img);
    if (xv.rank() != 4 || xv.dim(0) != n || xv.dim(2) != height || xv.dim(3) != width)
      throw std::invalid_argument("conv2d_broadcast: image " + to_string(xv.shape()) +
                                  " does not fit z " + to_string(zv.shape()));
    c_img = xv.dim(1);
  }
  if (wv.dim(1) != c_img + zv.dim(1))
    throw std::invalid_argument("conv2d_broadcast: w " + to_string(wv.shape()) + " needs " +
                                std::to_string(c_img + zv.dim(1)) + " input channels");
  kernels::Conv2dGeom geo{n, c_img + zv.dim(1), height, width, wv.dim(0), wv.dim(2), stride, pad};
  if (stride <= 0 || pad < 0 || geo.out_h() <= 0 || geo.out_w() <= 0)
    throw std::invalid_argument("conv2d_broadcast: bad stride/pad");
  Tensor y = Tensor::empty({n, geo.c_out, geo.out_h(), geo.out_w()});
  kernels::conv2d_broadcast_forward(geo, c_img, x_img.valid() ? g.value(x_img).data() : nullptr,
                                    zv.data(), wv.data(), bias_ptr(g, b, geo.c_out), y.data());
  return g.record(std::move(y), g.any_requires_grad({x_img, z, w, b}),
                  [x_img, z, w, b, geo, c_img](Graph& gr, Var self) {
                    kernels::conv2d_broadcast_backward(
                        geo, c_img, x_img.valid() ? gr.value(x_img).data() : nullptr,
                        gr.value(z).data(), gr.value(w).data(), gr.grad(self).data(),
                        grad_ptr(gr, x_img), grad_ptr(gr, z), grad_ptr(gr, w), grad_ptr(gr, b));
                  });
}

}  // namespace laof::nn
