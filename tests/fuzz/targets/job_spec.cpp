// Job specs as a client submits them: protobuf text, then key=value overrides.
// Input: spec text, optionally followed by a NUL byte and newline-separated overrides.
#include "jobs/job_spec.h"

#include <stdexcept>

#include "fuzz_targets.h"

namespace laof::fuzz {

int job_spec(const uint8_t* data, size_t size) {
  const std::string in(reinterpret_cast<const char*>(data), size);
  const size_t nul = in.find('\0');
  const std::string text = in.substr(0, nul);
  std::vector<std::string> overrides;
  if (nul != std::string::npos) {
    size_t s = nul + 1;
    while (s <= in.size() && overrides.size() < 16) {
      const size_t e = in.find('\n', s);
      overrides.push_back(in.substr(s, e == std::string::npos ? std::string::npos : e - s));
      if (e == std::string::npos) break;
      s = e + 1;
    }
  }
  proto::JobSpec spec;
  try {
    spec = jobs::parse_spec(text);
  } catch (const std::invalid_argument&) {
    return 0;
  }
  // What was accepted prints and parses back to the same message.
  const std::string printed = jobs::spec_text(spec);
  if (jobs::spec_text(jobs::parse_spec(printed)) != printed)
    throw std::logic_error("job spec does not round-trip through spec_text");
  try {
    jobs::apply_overrides(spec, overrides);
  } catch (const std::invalid_argument&) {
    return 0;
  }
  if (!spec.has_training()) return 0;
  try {
    const jobs::TrainingSetup s = jobs::training_setup(spec);
    // The setup's limits hold for everything training_setup accepts.
    if (s.steps < 1 || s.train.batch_size < 1 || s.train.micro_shards < 1 ||
        s.train.batch_size % s.train.micro_shards != 0 || s.image_size < 8 || s.image_size > 256)
      throw std::logic_error("training_setup accepted a setup outside its limits");
  } catch (const std::invalid_argument&) {
  }
  return 0;
}

}  // namespace laof::fuzz
