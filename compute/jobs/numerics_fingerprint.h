#pragma once
// The numerics fingerprint of a build on a CPU (issue 14, defect 5 "mixed hosts"): the
// SHA-256 (lowercase hex) of the flat bytes of one fixed training micro-shard -- its gradient
// then its statistics, float32 as stored in memory -- computed through the code path training
// uses (TrainingRun + Trainer::shard_gradient) for a fixed tiny model, seed and synthetic
// batch (kFingerprintSpec: LAOF on rolling_noise at 16 px, so the convolution, U-Net, VQ and
// flow kernels all take part). Two processes with the same fingerprint compute the same shard
// gradient bits; a different CPU, compiler, -march or library version usually changes them.
// The service's workers compute it at start and announce it; the coordinator admits only the
// workers whose fingerprint matches its reference (server/README.md). Changing the spec
// changes every fingerprint: the whole pool then needs the same new build, as it does anyway.
//
// Test-only hook: LAOF_TEST_FINGERPRINT_SALT=N (an integer, read only by
// numerics_fingerprint()) moves the first gradient element N floats up (std::nextafter)
// before hashing, as a host whose kernels round differently would. The compute code has no
// runtime switch that changes its bits (the kernels are chosen at compile time and results do
// not depend on the thread count), so the cluster tests need this to stand for another CPU.
#include <string>
#include <vector>

namespace laof::jobs {

// The fixed job spec (protobuf text) whose step 0, shard 0 gradient is fingerprinted.
extern const char* const kFingerprintSpec;

// SHA-256 hex of the bytes of grads then stats. Pure.
std::string gradient_fingerprint(const std::vector<float>& grads, const std::vector<float>& stats);

// The fingerprint of this build on this CPU, with `salt_ulps` as above (0: none). Takes well
// under a second.
std::string numerics_fingerprint(int salt_ulps);
// LAOF_TEST_FINGERPRINT_SALT as an integer, 0 when unset or empty; throws
// std::invalid_argument for anything but an integer in [-1000, 1000].
int fingerprint_salt_from_env();
// numerics_fingerprint(fingerprint_salt_from_env()).
std::string numerics_fingerprint();

// True for 64 lowercase hex digits (the form above).
bool is_fingerprint(const std::string& s);

}  // namespace laof::jobs
