#include "nn/ops/linear.h"

#include <Eigen/Core>
#include <stdexcept>
#include <vector>

#include "nn/kernels/flops.h"

namespace laof::nn {
namespace {
using MatR = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MapR = Eigen::Map<MatR>;
using CMapR = Eigen::Map<const MatR>;
using CVec = Eigen::Map<const Eigen::RowVectorXf>;
using Vec = Eigen::Map<Eigen::RowVectorXf>;
}  // namespace

Var linear(Graph& g, Var x, Var w, Var b) {
  const Tensor& xv = g.value(x);
  const Tensor& wv = g.value(w);
  if (xv.rank() != 2 || wv.rank() != 2 || xv.dim(1) != wv.dim(1))
    throw std::invalid_argument("linear: x " + to_string(xv.shape()) + " and w " +
                                to_string(wv.shape()) + " do not fit ([N,in] x [out,in])");
  const int n = xv.dim(0), in = xv.dim(1), out = wv.dim(0);
  if (b.valid()) check_shape(g.value(b), {out}, "linear bias");
  const uint64_t pass = 2ull * static_cast<uint64_t>(n) * static_cast<uint64_t>(in) *
                        static_cast<uint64_t>(out);  // kernels/flops.h
  kernels::add_flops(pass);
  Tensor y = Tensor::empty({n, out});
  MapR Y(y.data(), n, out);
  Y.noalias() = CMapR(xv.data(), n, in) * CMapR(wv.data(), out, in).transpose();
  if (b.valid()) Y.rowwise() += CVec(g.value(b).data(), out);
  return g.record(std::move(y), g.any_requires_grad({x, w, b}),
                  [x, w, b, n, in, out, pass](Graph& gr, Var self) {
                    kernels::add_flops(
                        pass * ((gr.requires_grad(x) ? 1u : 0u) + (gr.requires_grad(w) ? 1u : 0u)));
                    CMapR dY(gr.grad(self).data(), n, out);
                    if (gr.requires_grad(x))
                      MapR(gr.grad(x).data(), n, in).noalias() +=
                          dY * CMapR(gr.value(w).data(), out, in);
                    if (gr.requires_grad(w))
                      MapR(gr.grad(w).data(), out, in).noalias() +=
                          dY.transpose() * CMapR(gr.value(x).data(), n, in);
                    if (b.valid() && gr.requires_grad(b)) {
                      // db = sum over rows, rows added in order. Not Eigen's colwise().sum(): its
                      // summation order depends on where the gradient buffer starts (packet-aligned
                      // columns vs scalar head / tail), so the result would depend on the heap
                      // (tests/methods/test_alignment.cpp).
                      float* db = gr.grad(b).data();
                      const float* d = gr.grad(self).data();
                      std::vector<float> acc(d, d + out);
                      for (int r = 1; r < n; ++r)
                        for (int j = 0; j < out; ++j)
                          acc[static_cast<size_t>(j)] += d[static_cast<int64_t>(r) * out + j];
                      for (int j = 0; j < out; ++j) db[j] += acc[static_cast<size_t>(j)];
                    }
                  });
}

}  // namespace laof::nn
