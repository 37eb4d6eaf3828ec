#pragma once
// linear(x, w, b): y = x w^T + b.   x [N, in], w [out, in], b [out] (b may be invalid) -> y [N,
// out]
#include "nn/graph.h"

namespace laof::nn {
Var linear(Graph& g, Var x, Var w, Var b);
}
