#include "jobs/numerics_fingerprint.h"

#include <cmath>
#include <cstdlib>
#include <limits>
#include <stdexcept>

#include "io/sha256.h"
#include "jobs/job_spec.h"
#include "nn/shards.h"

namespace laof::jobs {

const char* const kFingerprintSpec = R"(name: "numerics-fingerprint"
training {
  data { synthetic: "rolling_noise" }
  model {
    method: "laof"
    image_size: 16
    impala_channels: [4, 8, 8]
    impala_features: 32
    unet_base: 4
  }
  steps: 1
  batch_size: 8
  micro_shards: 2
  seed: 20261216
}
)";

std::string gradient_fingerprint(const std::vector<float>& grads, const std::vector<float>& stats) {
  io::Sha256 h;
  h.update(grads.data(), grads.size() * sizeof(float));
  h.update(stats.data(), stats.size() * sizeof(float));
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (uint8_t b : h.finish()) {
    out += hex[b >> 4];
    out += hex[b & 15];
  }
  return out;
}

std::string numerics_fingerprint(int salt_ulps) {
  const TrainingRun run(training_setup(parse_spec(kFingerprintSpec, "fingerprint spec")), 1);
  nn::ShardBuffers out;
  out.reset(run.model.store(), methods::kNumMetrics);
  run.trainer.shard_gradient(0, 0, out);
  if (out.grads.empty()) throw std::logic_error("numerics fingerprint: the model has no gradient");
  const float dir = salt_ulps > 0 ? std::numeric_limits<float>::infinity()
                                  : -std::numeric_limits<float>::infinity();
  for (int i = 0; i < std::abs(salt_ulps); ++i) out.grads[0] = std::nextafter(out.grads[0], dir);
  return gradient_fingerprint(out.grads, out.stats);
}

int fingerprint_salt_from_env() {
  const char* v = std::getenv("LAOF_TEST_FINGERPRINT_SALT");
  if (v == nullptr || *v == 0) return 0;
  char* end = nullptr;
  const long n = std::strtol(v, &end, 10);
  if (*end != 0 || n < -1000 || n > 1000)
    throw std::invalid_argument(std::string("LAOF_TEST_FINGERPRINT_SALT='") + v +
                                "': expected an integer in [-1000, 1000]");
  return static_cast<int>(n);
}

std::string numerics_fingerprint() {
  return numerics_fingerprint(fingerprint_salt_from_env());
}

bool is_fingerprint(const std::string& s) {
  if (s.size() != 64) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

}  // namespace laof::jobs
