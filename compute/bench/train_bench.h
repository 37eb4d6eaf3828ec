#pragma once
// Benchmark of full stage-1 training steps (not a test: timings depend on the machine).
// Prints one JSON object per line, all measured in this run:
//   {"figure":"train_step","method":"laof","width":1,"batch":32,"micro_shards":M,"threads":T,
//    "steps":N,"stat":"median","s_per_step":..,"cpu_s_per_step":..,"samples_per_s":..,
//    "pytorch_reference_samples_per_s":..,"ratio_to_pytorch":..,"gflop_per_sample":..,
//    "gflops":..,"sgemm_gflops_same_threads":..,"fraction_of_sgemm":..,
//    "step_tensor_peak_mib":..,"step_vmhwm_mib":..,"step_vmhwm_rise_mib":..,"peak_rss_mib":..}
// for LAPO and LAOF at width 1 (IMPALA 64,128,128; U-Net base 24; batch 32) and width 1/4
// (16,32,32; base 8) at batch 64 and at batch 32, 64x64 frames, and width 1/4 at batch 32 with
// 32x32 frames, on `threads` threads, micro_shards = threads; then the benchmark regime
// ("train_step_regime32", below). The PyTorch numbers are the ones quoted in issue 2 (PyTorch
// 1.13 CPU on this machine kind), not measured by this run; 0 where none was quoted
// (deploy/bench/torch_step.py measures them).
// cpu_s_per_step: the median over the timed steps of the process's CPU time (all threads) during
// the step, the work a step costs; on a shared machine it swings less than s_per_step.
// gflop_per_sample: the FLOPs the kernels performed in the timed steps (nn/kernels/flops.h:
// convolutions, transposed convolutions, the broadcast latent as computed, linears; forward and
// backward) per sample; gflops = gflop_per_sample * samples_per_s; fraction_of_sgemm divides it
// by the SGEMM rate on the same thread count measured at the start of this run (the roofline).
// Memory of one step alone, each the largest over the timed steps (bookkeeping outside the
// timed region):
//   step_tensor_peak_mib: the high-water mark of live tensor storage (nn::storage_bytes(),
//     nn/tensor.h: every activation, gradient and workspace tensor of all shards on all
//     threads at once) during the step, reset just before it. Excludes the flat parameter,
//     optimizer and per-shard gradient buffers (std::vector, alive across steps) and the
//     blocks the storage cache keeps for reuse between steps. With shards running at once on
//     several threads it depends on how their phases overlap, so it varies between runs (LAOF
//     32 px: 125-157 MiB seen); threads 1 gives the one-shard-at-a-time peak.
//   step_vmhwm_mib: the process's peak resident set during the step (VmHWM of
//     /proc/self/status after resetting it through /proc/self/clear_refs just before the
//     step): everything resident, including the model, the optimizer and the storage cache,
//     which also holds the blocks of the figures before it in this run; for one model's own
//     figure run it alone in a process (`laof bench nn --only train --figures laof/0.25/32/32`).
//   step_vmhwm_rise_mib: step_vmhwm_mib minus the resident set (VmRSS) when the step began.
// peak_rss_mib is the process's peak resident set over the whole figure (construction, warm-up
// step and timed steps). The VmHWM fields are -1 where the kernel does not allow the reset.
#include <ostream>
#include <string>

namespace laof::bench {
// filter: only the figures whose label "method/width/image/batch" ("laof/0.25/64/32"; the
// regime's are "regime/lapo", "regime/laof", "regime/supervised", with the transformer backbone
// "regime_st/lapo", "regime_st/laof") contains it; empty: all. steps:
// timed steps per figure (0: 2 when quick, else 5).
void run_train_bench(std::ostream& out, bool quick, int threads, const std::string& filter = "",
                     int steps = 0);
}  // namespace laof::bench
