// The wire's enums (transport/wire_enums.h): every value's text round-trips, unknown texts and
// out-of-range values are refused with a message naming the field, and a received sample
// carrying an out-of-range value is rejected by validation.
#include <gtest/gtest.h>

#include <sstream>

#include "coordinator/journal.h"
#include "transport/wire.h"

namespace laof::service {
namespace {

template <class E>
void expect_round_trip(std::initializer_list<std::pair<E, const char*>> all) {
  EXPECT_EQ(static_cast<int32_t>(all.size()), enum_count<E>());
  for (const auto& [e, text] : all) {
    EXPECT_EQ(to_string(e), text);
    EXPECT_EQ(from_string<E>(text, "field"), e) << text;
    EXPECT_EQ(parse_enum<E>(text), e) << text;
    EXPECT_EQ(check_enum(e, "field"), "");
    std::ostringstream os;
    os << e;
    EXPECT_EQ(os.str(), text);
  }
}

TEST(WireEnums, EveryValueRoundTripsThroughItsText) {
  // The texts these fields had as strings on the wire and in journals.
  expect_round_trip<JobState>({{JobState::kQueued, "queued"},
                               {JobState::kRunning, "running"},
                               {JobState::kDone, "done"},
                               {JobState::kFailed, "failed"},
                               {JobState::kCancelled, "cancelled"},
                               {JobState::kRejected, "rejected"}});
  expect_round_trip<JobKind>({{JobKind::kNone, "none"},
                              {JobKind::kTraining, "training"},
                              {JobKind::kDataset, "dataset"},
                              {JobKind::kFlow, "flow"},
                              {JobKind::kEvaluation, "evaluation"},
                              {JobKind::kPpo, "ppo"},
                              {JobKind::kFeatures, "features"}});
  expect_round_trip<TaskKind>({{TaskKind::kTrainShard, "train_shard"},
                               {TaskKind::kDistillShard, "distill_shard"},
                               {TaskKind::kEvaluate, "evaluate"},
                               {TaskKind::kFlowPart, "flow_part"},
                               {TaskKind::kFlowMerge, "flow_merge"},
                               {TaskKind::kDatasetEpisodes, "dataset_episodes"},
                               {TaskKind::kDatasetMerge, "dataset_merge"},
                               {TaskKind::kOwnRanges, "own_ranges"},
                               {TaskKind::kApplyRanges, "apply_ranges"},
                               {TaskKind::kReleaseRanges, "release_ranges"},
                               {TaskKind::kPpoRollout, "ppo_rollout"},
                               {TaskKind::kPpoShard, "ppo_shard"},
                               {TaskKind::kPpoEval, "ppo_eval"},
                               {TaskKind::kFeaturesFile, "features_file"},
                               {TaskKind::kEvaluateRollout, "evaluate_rollout"}});
  expect_round_trip<WorkerState>({{WorkerState::kIdle, "idle"},
                                  {WorkerState::kBusy, "busy"},
                                  {WorkerState::kStopping, "stopping"}});
}

TEST(WireEnums, UnknownTextsAndOutOfRangeValuesAreRefusedNamingTheField) {
  EXPECT_EQ(parse_enum<JobState>("finished"), std::nullopt);
  EXPECT_EQ(parse_enum<JobState>("Done"), std::nullopt);  // case matters
  EXPECT_EQ(parse_enum<TaskKind>(""), std::nullopt);
  try {
    from_string<WorkerState>("sleeping", "worker w1 state");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("worker w1 state"), std::string::npos) << what;
    EXPECT_NE(what.find("'sleeping'"), std::string::npos) << what;
    EXPECT_NE(what.find("idle|busy|stopping"), std::string::npos) << what;
  }
  const std::string e = check_enum(static_cast<JobState>(6), "job status j: state");
  EXPECT_NE(e.find("job status j: state"), std::string::npos) << e;
  EXPECT_NE(e.find("6"), std::string::npos) << e;
  EXPECT_NE(check_enum(static_cast<TaskKind>(-1), "kind"), "");
  EXPECT_EQ(to_string(static_cast<WorkerState>(99)), "invalid(99)");
}

TEST(WireEnums, TerminalStatesAndTasksWithParameters) {
  for (JobState s : {JobState::kDone, JobState::kFailed, JobState::kCancelled, JobState::kRejected})
    EXPECT_TRUE(terminal(s)) << s;
  EXPECT_FALSE(terminal(JobState::kQueued));
  EXPECT_FALSE(terminal(JobState::kRunning));
  EXPECT_TRUE(needs_parameters(TaskKind::kTrainShard));
  EXPECT_TRUE(needs_parameters(TaskKind::kDistillShard));
  for (TaskKind k : {TaskKind::kEvaluate, TaskKind::kFlowPart, TaskKind::kFlowMerge,
                     TaskKind::kDatasetEpisodes, TaskKind::kDatasetMerge})
    EXPECT_FALSE(needs_parameters(k)) << k;
  for (TaskKind k : {TaskKind::kOwnRanges, TaskKind::kApplyRanges, TaskKind::kReleaseRanges}) {
    EXPECT_FALSE(needs_parameters(k)) << k;
    EXPECT_TRUE(range_command(k)) << k;
  }
  EXPECT_FALSE(range_command(TaskKind::kTrainShard));
}

// Samples as they arrive (C structs): a value outside the IDL enum survives conversion and is
// rejected by validate() with the field named; a valid one passes.
TEST(WireEnums, ReceivedSamplesWithAnOutOfRangeValueAreRejectedByValidation) {
  std::string id = "w1", empty, fp;
  laof_wire_WorkerStatus w{};
  w.worker_id = id.data();
  w.host = w.job_id = w.numerics_fingerprint = empty.data();
  w.threads = 2;
  set_wire_enum(w.state, laof_wire_WORKER_BUSY);
  EXPECT_EQ(validate(from_wire(w)), "");
  EXPECT_EQ(from_wire(w).state, WorkerState::kBusy);
  set_wire_enum(w.state, 7);
  const std::string ew = validate(from_wire(w));
  EXPECT_NE(ew.find("worker w1: state"), std::string::npos) << ew;

  std::string job = "job-1", spec = "name: \"x\"", text;
  std::vector<int64_t> tasks = {0, 1};
  laof_wire_Assign a{};
  a.worker_id = id.data();
  a.job_id = job.data();
  a.spec_text = spec.data();
  a.tasks._buffer = tasks.data();
  a.tasks._length = a.tasks._maximum = 2;
  set_wire_enum(a.kind, laof_wire_TASK_FLOW_MERGE);
  EXPECT_EQ(validate(from_wire(a)), "");
  EXPECT_EQ(from_wire(a).kind, TaskKind::kFlowMerge);
  set_wire_enum(a.kind, 1000);
  const std::string ea = validate(from_wire(a));
  EXPECT_NE(ea.find("assignment of job job-1: kind"), std::string::npos) << ea;

  laof_wire_JobStatus s{};
  s.job_id = job.data();
  s.request_id = s.name = s.stage = s.message = s.waiting_for = empty.data();
  set_wire_enum(s.kind, laof_wire_KIND_FLOW);
  set_wire_enum(s.state, laof_wire_JOB_CANCELLED);
  EXPECT_EQ(validate(from_wire(s)), "");
  EXPECT_EQ(from_wire(s).state, JobState::kCancelled);
  set_wire_enum(s.state, -3);
  EXPECT_NE(validate(from_wire(s)).find("job status job-1: state"), std::string::npos);
  set_wire_enum(s.state, laof_wire_JOB_DONE);
  set_wire_enum(s.kind, 7);
  EXPECT_NE(validate(from_wire(s)).find("job status job-1: kind"), std::string::npos);

  laof_wire_JobResult r{};
  r.job_id = job.data();
  r.params_sha256 = r.checkpoint = r.details_json = empty.data();
  set_wire_enum(r.state, 6);
  EXPECT_NE(validate(from_wire(r)).find("job result job-1: state"), std::string::npos);
}

// Journals keep the texts: a journal of an earlier version (states and task kinds as text)
// replays to the enums, and an unknown task kind or state is a skipped record.
TEST(WireEnums, JournalRecordsUseTheTexts) {
  const JournalState st = replay_journal(
      "submitted 3 100 req\nstate running\ntask flow_part 7 w1\ntask dataset_merge 0 w2\n"
      "task nosuch 1 w1\nstate rejected\nstate sleeping\n");
  EXPECT_EQ(st.state, JobState::kRunning);
  EXPECT_TRUE(st.tasks_done.count({TaskKind::kFlowPart, 7}));
  EXPECT_TRUE(st.tasks_done.count({TaskKind::kDatasetMerge, 0}));
  EXPECT_EQ(st.tasks_done.size(), 2u);
  ASSERT_EQ(st.skipped.size(), 3u);
  EXPECT_EQ(st.skipped[0], "task nosuch 1 w1");
}

}  // namespace
}  // namespace laof::service
