#include "coordinator/admission.h"

#include <stdexcept>

#include "jobs/numerics_fingerprint.h"

namespace laof::service {

std::string parse_fingerprint_option(const std::string& value) {
  if (value == kAnyFingerprint) return value;
  std::string v = value;
  for (char& c : v)
    if (c >= 'A' && c <= 'F') c = static_cast<char>(c - 'A' + 'a');
  if (!jobs::is_fingerprint(v))
    throw std::invalid_argument("--numerics-fingerprint '" + value +
                                "': expected 'any' or 64 hex digits (a worker's fingerprint, as "
                                "`laof workers` or `laof-worker --print-fingerprint` shows it)");
  return v;
}

std::string admission_refusal(const std::string& expected, const std::string& fingerprint) {
  if (expected == kAnyFingerprint || fingerprint == expected) return "";
  if (fingerprint.empty())
    return "announces no numerics fingerprint (an older worker build?); the pool's is " + expected;
  return "numerics fingerprint " + fingerprint + " is not the pool's " + expected +
         " (another CPU, compiler or build: its shard gradients would have other bits)";
}

}  // namespace laof::service
