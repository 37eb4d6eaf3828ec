#pragma once
// The enumerations of the wire (idl/laof_service.idl: JobState, JobKind, TaskKind,
// WorkerState) as C++ enums, with one text form each. The text is what users and files see:
// the journal's records (server/coordinator/journal.h), the logs, `laof status|workers` and their
// --json output; it is the text these fields had when they were strings on the wire, so
// journals written before replay unchanged.
//   to_string(e)             the text; "invalid(<n>)" for a value outside the enum
//   from_string<E>(s, what)  the value; throws std::invalid_argument naming `what` and the
//                            accepted texts when `s` is none of them
//   parse_enum<E>(s)         the value, or std::nullopt
//   check_enum(e, what)      validation of a received value: "" or the reason, naming `what`
// The C++ values equal the IDL ones (static_asserts in wire_enums.cpp); a received value is
// copied as it is and judged by check_enum (validate() in wire.h), never trusted.
#include <cstdint>
#include <iosfwd>
#include <iterator>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace laof::service {

enum class JobState : int32_t { kQueued, kRunning, kDone, kFailed, kCancelled, kRejected };
enum class JobKind : int32_t { kNone, kTraining, kDataset, kFlow, kEvaluation, kPpo, kFeatures };
enum class TaskKind : int32_t {
  kTrainShard,    // Trainer::shard_gradient of (step, shard); parameters follow
  kDistillShard,  // Distiller::shard_gradient (an evaluation job's stage 2); parameters follow
  kEvaluate,      // the rest of an evaluation job, on every thread of a worker
  kFlowPart,      // jobs/task_specs.h: outputs written to the shared dataset directory
  kFlowMerge,
  kDatasetEpisodes,
  kDatasetMerge,
  // The sharded reduction (issue 14): commands to a range owner, handled on arrival (never
  // scheduled as tasks; workers/range_owner.h).
  kOwnRanges,
  kApplyRanges,
  kReleaseRanges,
  // PPO (server/coordinator/ppo_driver.h): parameters | task inputs follow.
  kPpoRollout,       // PpoModel::rollout of rollout groups
  kPpoShard,         // PpoModel::shard_gradient of one update's micro-shards
  kPpoEval,          // greedy evaluation groups (jobs/ppo_job.h ppo_eval_group)
  kFeaturesFile,     // jobs/task_specs.h: one dataset file's features, written next to it
  kEvaluateRollout,  // evaluation jobs: one group of stage-3 rollouts (evaluation_driver.h)
};
enum class WorkerState : int32_t { kIdle, kBusy, kStopping };

// done, failed, cancelled or rejected: the job changes no more.
bool terminal(JobState s);
// train_shard, distill_shard or a ppo task: the assignment's parameters follow on laof_params.
bool needs_parameters(TaskKind k);
// own_ranges, apply_ranges or release_ranges: a range owner's command.
bool range_command(TaskKind k);

// The texts of an enum, indexed by value (contiguous from 0).
template <class E>
struct EnumTexts;
template <>
struct EnumTexts<JobState> {
  static constexpr const char* kName = "job state";
  static constexpr const char* kTexts[] = {"queued", "running",   "done",
                                           "failed", "cancelled", "rejected"};
};
template <>
struct EnumTexts<JobKind> {
  static constexpr const char* kName = "job kind";
  static constexpr const char* kTexts[] = {"none",       "training", "dataset", "flow",
                                           "evaluation", "ppo",      "features"};
};
template <>
struct EnumTexts<TaskKind> {
  static constexpr const char* kName = "task kind";
  static constexpr const char* kTexts[] = {
      "train_shard",      "distill_shard", "evaluate",   "flow_part",     "flow_merge",
      "dataset_episodes", "dataset_merge", "own_ranges", "apply_ranges",  "release_ranges",
      "ppo_rollout",      "ppo_shard",     "ppo_eval",   "features_file", "evaluate_rollout"};
};
template <>
struct EnumTexts<WorkerState> {
  static constexpr const char* kName = "worker state";
  static constexpr const char* kTexts[] = {"idle", "busy", "stopping"};
};

template <class E>
constexpr int32_t enum_count() {
  return static_cast<int32_t>(std::size(EnumTexts<E>::kTexts));
}
template <class E>
constexpr bool in_range(E e) {
  return static_cast<int32_t>(e) >= 0 && static_cast<int32_t>(e) < enum_count<E>();
}

template <class E>
std::string to_string(E e) {
  if (!in_range(e)) return "invalid(" + std::to_string(static_cast<int32_t>(e)) + ")";
  return EnumTexts<E>::kTexts[static_cast<int32_t>(e)];
}

template <class E>
std::optional<E> parse_enum(std::string_view s) {
  for (int32_t i = 0; i < enum_count<E>(); ++i)
    if (s == EnumTexts<E>::kTexts[i]) return static_cast<E>(i);
  return std::nullopt;
}

// "a|b|c": the accepted texts, for messages.
template <class E>
std::string enum_texts() {
  std::string r;
  for (const char* t : EnumTexts<E>::kTexts) r += (r.empty() ? "" : "|") + std::string(t);
  return r;
}

template <class E>
E from_string(std::string_view s, const std::string& what) {
  if (auto e = parse_enum<E>(s)) return *e;
  throw std::invalid_argument(what + ": unknown " + EnumTexts<E>::kName + " '" +
                              std::string(s.substr(0, 32)) + "' (expected " + enum_texts<E>() +
                              ")");
}

template <class E>
std::string check_enum(E e, const std::string& what) {
  if (in_range(e)) return "";
  return what + " has " + EnumTexts<E>::kName + " value " +
         std::to_string(static_cast<int32_t>(e)) + ", outside 0.." +
         std::to_string(enum_count<E>() - 1);
}

// For messages and test output: the text.
std::ostream& operator<<(std::ostream& os, JobState e);
std::ostream& operator<<(std::ostream& os, JobKind e);
std::ostream& operator<<(std::ostream& os, TaskKind e);
std::ostream& operator<<(std::ostream& os, WorkerState e);

}  // namespace laof::service
