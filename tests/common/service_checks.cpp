#include "service_checks.h"

#include <sstream>

#include "io/files.h"
#include "io/json.h"
#include "io/sha256.h"
#include "jobs/job_spec.h"

namespace laof::testutil {
namespace {

const io::Json* find_key(const io::Json& j, const std::string& key) {
  if (j.is_object()) {
    for (const auto& [k, v] : j.items()) {
      if (k == key) return &v;
      if (const io::Json* f = find_key(v, key)) return f;
    }
  } else if (j.is_array()) {
    for (const auto& v : j)
      if (const io::Json* f = find_key(v, key)) return f;
  }
  return nullptr;
}

}  // namespace

std::string reference_sha(const std::string& file, const std::vector<std::string>& overrides) {
  proto::JobSpec spec = jobs::parse_spec(io::read_file(std::string(LAOF_TEST_JOBS) + "/" + file));
  jobs::apply_overrides(spec, overrides);
  jobs::TrainingRun run(jobs::training_setup(spec), 2);
  while (run.trainer.steps_done() < run.setup.steps) run.trainer.step();
  return io::sha256_floats(run.trainer.params());
}

std::string json_field(const std::string& text, const std::string& key) {
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] != '{') continue;
    io::Json j;
    try {
      j = io::parse_json(line, "--json output");
    } catch (const std::exception&) {
      continue;
    }
    if (const io::Json* v = find_key(j, key))
      return v->is_string() ? v->get<std::string>() : v->dump();
  }
  return "";
}

}  // namespace laof::testutil
