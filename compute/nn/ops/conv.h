#pragma once
// Convolution ops (NCHW, float32); the arithmetic lives in nn/kernels/conv.h.
//   conv2d(x, w, b, stride, pad)   x [N,C,H,W], w [O,C,k,k], b [O] (optional)
//       y[n,o,i,j] = b[o] + sum_{c,u,v} w[o,c,u,v] x[n,c,i*s+u-p, j*s+v-p]     (zero padding)
//   conv_transpose2x2(x, w, b)     x [N,C,H,W], w [C,O,2,2] -> y [N,O,2H,2W]
//       y[n,o,2i+a,2j+b] = b[o] + sum_c x[n,c,i,j] w[c,o,a,b]
//   conv2d_broadcast(x_img, z, w, b, h, w, stride, pad)
//       exactly conv2d(concat_channels(x_img, broadcast_hw(z, H, W)), w, b) for x_img [N,C1,H,W]
//       (x_img may be invalid: C1 = 0) and z [N,C2], w [O,C1+C2,k,k], at a fraction of the cost:
//       the broadcast channels are spatially constant, so their part of the output depends only
//       on which kernel taps fall inside the image.
#include "nn/graph.h"

namespace laof::nn {
Var conv2d(Graph& g, Var x, Var w, Var b, int stride, int pad);
Var conv_transpose2x2(Graph& g, Var x, Var w, Var b);
Var conv2d_broadcast(Graph& g, Var x_img, Var z, Var w, Var b, int height, int width, int stride,
                     int pad);
}  // namespace laof::nn
