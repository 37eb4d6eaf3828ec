#include "transport/wire_enums.h"

#include <ostream>

#include "laof_service.h"

namespace laof::service {

// The C++ values are the IDL's: conversion is a cast both ways.
static_assert(static_cast<int>(JobState::kQueued) == laof_wire_JOB_QUEUED);
static_assert(static_cast<int>(JobState::kRejected) == laof_wire_JOB_REJECTED);
static_assert(static_cast<int>(JobKind::kNone) == laof_wire_KIND_NONE);
static_assert(static_cast<int>(JobKind::kEvaluation) == laof_wire_KIND_EVALUATION);
static_assert(static_cast<int>(JobKind::kPpo) == laof_wire_KIND_PPO);
static_assert(static_cast<int>(JobKind::kFeatures) == laof_wire_KIND_FEATURES);
static_assert(static_cast<int>(TaskKind::kTrainShard) == laof_wire_TASK_TRAIN_SHARD);
static_assert(static_cast<int>(TaskKind::kDatasetMerge) == laof_wire_TASK_DATASET_MERGE);
static_assert(static_cast<int>(TaskKind::kReleaseRanges) == laof_wire_TASK_RELEASE_RANGES);
static_assert(static_cast<int>(TaskKind::kPpoEval) == laof_wire_TASK_PPO_EVAL);
static_assert(static_cast<int>(TaskKind::kFeaturesFile) == laof_wire_TASK_FEATURES_FILE);
static_assert(static_cast<int>(TaskKind::kEvaluateRollout) == laof_wire_TASK_EVALUATE_ROLLOUT);
static_assert(static_cast<int>(WorkerState::kIdle) == laof_wire_WORKER_IDLE);
static_assert(static_cast<int>(WorkerState::kStopping) == laof_wire_WORKER_STOPPING);
static_assert(enum_count<JobState>() == laof_wire_JOB_REJECTED + 1);
static_assert(enum_count<JobKind>() == laof_wire_KIND_FEATURES + 1);
static_assert(enum_count<TaskKind>() == laof_wire_TASK_EVALUATE_ROLLOUT + 1);
static_assert(enum_count<WorkerState>() == laof_wire_WORKER_STOPPING + 1);

bool terminal(JobState s) {
  return s == JobState::kDone || s == JobState::kFailed || s == JobState::kCancelled ||
         s == JobState::kRejected;
}

bool needs_parameters(TaskKind k) {
  return k == TaskKind::kTrainShard || k == TaskKind::kDistillShard || k == TaskKind::kPpoRollout ||
         k == TaskKind::kPpoShard || k == TaskKind::kPpoEval;
}

bool range_command(TaskKind k) {
  return k == TaskKind::kOwnRanges || k == TaskKind::kApplyRanges || k == TaskKind::kReleaseRanges;
}

std::ostream& operator<<(std::ostream& os, JobState e) {
  return os << to_string(e);
}
std::ostream& operator<<(std::ostream& os, JobKind e) {
  return os << to_string(e);
}
std::ostream& operator<<(std::ostream& os, TaskKind e) {
  return os << to_string(e);
}
std::ostream& operator<<(std::ostream& os, WorkerState e) {
  return os << to_string(e);
}

}  // namespace laof::service
