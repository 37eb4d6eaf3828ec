#pragma once
// Factories of the task classes (one .cpp per task). Internal to laof_envs: use make_env().
#include <memory>

#include "envs/env.h"

namespace laof::envs {

std::unique_ptr<Env> make_fish(const TaskInfo& info, const Knobs& k);
std::unique_ptr<Env> make_chase(const TaskInfo& info, const Knobs& k);
std::unique_ptr<Env> make_leap(const TaskInfo& info, const Knobs& k);
std::unique_ptr<Env> make_heist(const TaskInfo& info, const Knobs& k);
std::unique_ptr<Env> make_reach(const TaskInfo& info, const Knobs& k);

}  // namespace laof::envs
