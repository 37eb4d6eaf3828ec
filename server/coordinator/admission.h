#pragma once
// Which workers may join a pool (issue 14, defect 5 "mixed hosts"). Every worker announces
// its numerics fingerprint (compute/jobs/numerics_fingerprint.h: the SHA-256 of one fixed
// micro-shard gradient on its build and CPU). The coordinator holds one reference for all its
// jobs -- by default its own fingerprint, computed at start, or the value of
// --numerics-fingerprint -- and gives tasks only to workers that match it: workers that would
// compute other bits (another CPU under -march=native, another compiler or build) are refused
// with the reason, so a job's result does not depend on which duplicate arrived first.
#include <string>

namespace laof::service {

// --numerics-fingerprint's value that admits every worker (a pool the operator vouches for).
inline constexpr char kAnyFingerprint[] = "any";

// The reference from --numerics-fingerprint: "any", or 64 hex digits (upper case is folded to
// lower). Throws std::invalid_argument with the reason for anything else.
std::string parse_fingerprint_option(const std::string& value);

// "" when a worker announcing `fingerprint` ("" if it announces none) is admitted under the
// reference `expected`; otherwise the reason it is refused, naming both fingerprints.
std::string admission_refusal(const std::string& expected, const std::string& fingerprint);

}  // namespace laof::service
