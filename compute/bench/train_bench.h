#pragma once
// Benchmark of full stage-1 training steps (not a test: timings depend on the machine).
// Prints one JSON object per line, all measured in this run:
//   {"figure":"train_step","method":"laof","width":1,"batch":32,"micro_shards":M,"threads":T,
//    "steps":N,"stat":"median","s_per_step":..,"samples_per_s":..,
//    "pytorch_reference_samples_per_s":..,"ratio_to_pytorch":..,"gflop_per_sample":..,
//    "gflops":..,"sgemm_gflops_same_threads":..,"fraction_of_sgemm":..,"peak_rss_mib":..}
// for LAPO and LAOF at width 1 (IMPALA 64,128,128; U-Net base 24; batch 32) and width 1/4
// (16,32,32; base 8; batch 64), 64x64 frames, on `threads` threads. The PyTorch numbers are the
// ones quoted in issue 2 (PyTorch 1.13 CPU on this machine kind), not measured by this run.
// gflop_per_sample: the FLOPs the kernels performed in the timed steps (nn/kernels/flops.h:
// convolutions, transposed convolutions, the broadcast latent as computed, linears; forward and
// backward) per sample; gflops = gflop_per_sample * samples_per_s; fraction_of_sgemm divides it
// by the SGEMM rate on the same thread count measured at the start of this run (the roofline).
// peak_rss_mib is the process's peak resident set during that figure (VmHWM after resetting
// it through /proc/self/clear_refs; -1 where the kernel does not allow the reset).
#include <ostream>

namespace laof::bench {
void run_train_bench(std::ostream& out, bool quick, int threads);
}
