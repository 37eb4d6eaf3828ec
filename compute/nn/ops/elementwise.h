#pragma once
// Shape-preserving and shape-moving ops without parameters.
//   relu(x)            y = max(x, 0)                          any shape
//   tanh_op(x)         y = tanh(x)                            any shape
//   scale(x, a, b)     y = a * x + b                          any shape
//   add(x, y)          x + y                                  equal shapes (residual add)
//   sub(x, y)          x - y                                  equal shapes
//   concat_channels    [N,C1,H,W] ++ [N,C2,H,W] -> [N,C1+C2,H,W] (also [N,D1] ++ [N,D2])
//   broadcast_hw(z,H,W)  [N,C] -> [N,C,H,W], y[n,c,i,j] = z[n,c]
//   slice_channels(x, b, e)  [N,C,H,W] -> [N,e-b,H,W], channels [b, e)
//   reshape(x, shape)  same data, new shape (flatten: [N,C,H,W] -> [N,C*H*W])
//   weighted_sum({l_i},{w_i})  sum_i w_i * l_i of scalars (losses)
//   mean_all(x)        mean of all elements -> [1]
#include <vector>

#include "nn/graph.h"

namespace laof::nn {

Var relu(Graph& g, Var x);
Var tanh_op(Graph& g, Var x);
Var scale(Graph& g, Var x, float a, float b = 0.f);
Var add(Graph& g, Var x, Var y);
Var sub(Graph& g, Var x, Var y);
Var concat_channels(Graph& g, const std::vector<Var>& xs);
Var broadcast_hw(Graph& g, Var z, int h, int w);
Var slice_channels(Graph& g, Var x, int begin, int end);
Var reshape(Graph& g, Var x, Shape shape);
Var flatten(Graph& g, Var x);  // [N, ...] -> [N, prod(...)]
Var weighted_sum(Graph& g, const std::vector<Var>& scalars, const std::vector<float>& weights);
Var mean_all(Graph& g, Var x);

}  // namespace laof::nn
