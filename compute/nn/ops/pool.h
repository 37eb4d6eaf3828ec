#pragma once
// max_pool2d(x, k, stride, pad): y[n,c,i,j] = max over the k x k window at
// (i*stride - pad, j*stride - pad) of x, padding counting as -inf (PyTorch semantics).
// x [N,C,H,W] -> y [N,C,(H+2p-k)/s+1,(W+2p-k)/s+1]. The gradient goes to the first maximum of
// each window in row-major scan order. Used as 3x3 s2 p1 (IMPALA) and 2x2 s2 p0 (U-Net).
#include "nn/graph.h"

namespace laof::nn {
Var max_pool2d(Graph& g, Var x, int k, int stride, int pad);
}
