#include "transport/ppo_inputs.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace laof::service {
namespace {

float exact(int64_t v, const char* what) {
  if (v < 0 || v >= kMaxExactFloatInt)
    throw std::invalid_argument(std::string("ppo input: ") + what + " " + std::to_string(v) +
                                " is not below 2^24 (floats carry it exactly only there)");
  return static_cast<float>(v);
}

int64_t whole(const float*& p, const float* end, int64_t limit, const std::string& what) {
  if (p >= end) throw std::runtime_error("ppo rollout input ends before its " + what);
  const float v = *p++;
  if (!(v >= 0.f) || v != std::floor(v) || static_cast<int64_t>(v) >= limit)
    throw std::runtime_error("ppo rollout input: " + what + " " + std::to_string(v) +
                             " is not a whole number in [0, " + std::to_string(limit) + ")");
  return static_cast<int64_t>(v);
}

}  // namespace

void append_rollout_input(std::vector<float>& out, int group, int64_t iteration,
                          const std::vector<jobs::PpoCopy>& copies) {
  out.push_back(exact(group, "group"));
  out.push_back(exact(iteration, "iteration"));
  for (const jobs::PpoCopy& c : copies) {
    out.push_back(exact(static_cast<int64_t>(c.episode), "episode"));
    out.push_back(exact(static_cast<int64_t>(c.actions.size()), "replay length"));
    for (int a : c.actions) out.push_back(exact(a, "action"));
  }
}

RolloutInput read_rollout_input(const float*& p, const float* end, const jobs::PpoModel& model) {
  RolloutInput r;
  r.group = static_cast<int>(whole(p, end, model.groups(), "group"));
  r.iteration = whole(p, end, kMaxExactFloatInt, "iteration");
  const int count = model.group_size(r.group);
  for (int k = 0; k < count; ++k) {
    const std::string copy = "copy " + std::to_string(r.group * jobs::kRolloutGroup + k);
    jobs::PpoCopy c;
    c.episode = static_cast<uint64_t>(whole(p, end, kMaxExactFloatInt, copy + " episode"));
    const int64_t n = whole(p, end, kMaxExactFloatInt, copy + " replay length");
    if (end - p < n)
      throw std::runtime_error("ppo rollout input: " + copy + " has " + std::to_string(n) +
                               " actions, " + std::to_string(end - p) + " floats are left");
    for (int64_t j = 0; j < n; ++j)
      c.actions.push_back(static_cast<int>(whole(p, end, model.num_actions(), copy + " action")));
    r.copies.push_back(std::move(c));
  }
  return r;
}

}  // namespace laof::service
