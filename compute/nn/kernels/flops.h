#pragma once
// A process-wide count of the arithmetic the GEMM-like kernels actually perform, for the
// benchmark's FLOPs per sample and achieved GFLOP/s (issue 16). Each kernel adds, per call,
// 2 FLOPs per multiply-add it computes, from the call's shapes:
//   conv2d_forward                 2 n c_out oh ow c_in k k
//   conv2d_backward                the same for dx and again for dw (each only if requested)
//   conv_transpose2x2_forward      2 n c_in c_out 4 h w;  backward: the same per dx, dw
//   conv2d_broadcast_forward       the image channels as conv2d_forward, plus the latent part
//                                  as computed: 2 n c_out c_z k k (the tap table T) + n c_out
//                                  oh ow (one add per output), not the dense conv it replaces
//   conv2d_broadcast_backward      image channels as conv2d_backward; latent part n c_out oh ow
//                                  (the rectangle sums G) + 2 n c_out c_z k k per dz and dw
//   linear (ops/linear.cpp)        2 n in out forward; the same per dx and dw
// Bias additions, elementwise ops, pooling, norms and the quantiser's distances are not
// counted (they are memory-bound and a small share of the work). Counting is one relaxed
// atomic add per kernel call: cheap, and it never changes a result.
#include <cstdint>

namespace laof::nn::kernels {

void add_flops(uint64_t n);
uint64_t flops_counted();  // since the process started or the last reset
void reset_flops();

}  // namespace laof::nn::kernels
