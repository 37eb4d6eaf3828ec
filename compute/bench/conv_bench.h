// Micro-benchmark of the convolution kernels (compute/nn/kernels/conv.h) against the
// single-thread Eigen SGEMM rate of the same run. Not a test: timings depend on the machine.
#pragma once

#include <ostream>

namespace laof::bench {

// Prints one JSON object per line to `out`; every figure is measured in this run:
//   {"figure":"info","hardware_threads":..,"loadavg_1min":..,"quick":..}  (machine context)
//   {"figure":"sgemm","n":1024,"threads":1,"stat":"median","gflops":..,"gflops_best":..}
//     for n = 1024 and 2048 with threads = 1, and threads = 2 (two independent GEMMs on two
//     std::threads at once; gflops is the aggregate of both).
//   {"figure":"conv","shape":"64->64@32x32","batch":B,"k":3,"stride":1,"pad":1,"stat":"median",
//    "ms_fwd":..,"ms_bwd":..,"gflops_fwd":..,"gflops_bwd":..,"gflops_fwdbwd":..,
//    "ratio_to_sgemm":..,"gflops_fwdbwd_best":..,"ratio_to_sgemm_best":..,"effective":false}
//     for 6->64@64x64, 64->64@32x32, 128->128@16x16, 131->24@64x64 (broadcast kernel: 3 image
//     channels + 128 latent; FLOPs counted as the dense conv it replaces, "effective":true),
//     24->24@64x64, 24->12@64x64, 8->4@64x64; with quick=false also a few extra U-Net / IMPALA
//     shapes ("extra":true). Shapes are input channels -> output channels @ input resolution;
//     all are k=3, stride 1, pad 1 unless "k"/"stride"/"pad" say otherwise.
// FLOPs: fwd = 2*n*c_out*out_h*out_w*c_in*k*k; bwd = 2x fwd (data + weight gradients, all of dx,
// dw, db requested); gflops_fwdbwd = 3*fwd / (t_fwd + t_bwd);
// ratio_to_sgemm = gflops_fwdbwd / (threads=1, n=1024 sgemm gflops of this run).
// Each timing is the median of several repetitions after a warm-up call ("stat":"median"),
// measured with std::chrono::steady_clock; the *_best fields use the fastest repetition
// instead (conv and sgemm alike), which is the better estimate on a shared, loaded machine.
// quick = true uses fewer repetitions and only the listed shapes (whole run well under 20 s).
void run_conv_bench(std::ostream& out, bool quick);

// The Eigen SGEMM rate (n x n, median of `reps`) on 1 thread, or for threads >= 2 the aggregate
// of two independent GEMMs on two threads at once (the figures "sgemm" above).
double sgemm_gflops_median(int n, int reps, int threads);

}  // namespace laof::bench
