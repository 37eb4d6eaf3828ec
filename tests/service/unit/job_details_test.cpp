// A finished job's details as JSON (transport/job_details.h, proto/laof/job_details.proto):
// nothing is truncated or left unescaped, and the keys readers use keep their names and types.
#include "transport/job_details.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "coordinator/task_drivers.h"
#include "null_outbox.h"

namespace laof::service {
namespace {

// The training driver once wrote its details into a 1,024-byte buffer (a long worker list was
// cut off, leaving invalid JSON) and the flow driver wrote the dataset path unescaped.
TEST(JobDetails, LongWorkerIdsAndPathsWithQuotesComeBackIntact) {
  const std::string long_id(300, 'w');
  const std::string path = "/data/a \"quoted\" dir\\with\nnewline";
  proto::JobDetails d;
  d.set_steps(3);
  d.set_step_ms(rounded(12.34567, 3));
  d.set_coordinator_bytes_in(123456789012.0);
  d.set_dataset_dir(path);
  for (int i = 0; i < 20; ++i) d.add_workers(long_id + std::to_string(i));
  d.add_drained("w2");
  const std::string json = details_json(d);
  EXPECT_GT(json.size(), 20u * 300u);
  const proto::JobDetails back = parse_details_json(json);
  ASSERT_EQ(back.workers_size(), 20);
  EXPECT_EQ(back.workers(19), long_id + "19");
  EXPECT_EQ(back.dataset_dir(), path);
  // The forms readers match (`laof bench service` reads numbers with atof, the cluster tests
  // look for "drained":["w2"]): numbers unquoted, proto field names, compact.
  EXPECT_NE(json.find("\"steps\":3"), std::string::npos) << json;
  EXPECT_NE(json.find("\"step_ms\":12.346"), std::string::npos) << json;
  EXPECT_NE(json.find("\"coordinator_bytes_in\":123456789012"), std::string::npos) << json;
  EXPECT_NE(json.find("\"drained\":[\"w2\"]"), std::string::npos) << json;
  EXPECT_NE(json.find(R"("dataset_dir":"/data/a \"quoted\" dir\\with\nnewline")"),
            std::string::npos)
      << json;
  // Only what is set is written: a zero that was set is, an unset field is not.
  proto::JobDetails z;
  z.set_skipped(0);
  EXPECT_EQ(details_json(z), "{\"skipped\":0}");
}

TEST(JobDetails, APhasedJobNamesItsWorkersAndPhases) {
  const std::string long_id(300, 'x');
  PhasedDriver drv(
      "job-1", "spec",
      {{TaskKind::kFlowPart, "flow", {0, 1, 2}, {}}, {TaskKind::kFlowMerge, "merge", {0}, {}}},
      JournalState{});
  NullOutbox out;
  drv.next_batch();
  drv.dispatch(long_id, {0, 1}, out);
  drv.dispatch("w-2", {2}, out);
  const proto::JobDetails d = drv.details();
  EXPECT_EQ(d.tasks(), 4);
  EXPECT_EQ(d.flow(), 3);
  EXPECT_EQ(d.merge(), 1);
  EXPECT_FALSE(d.has_episodes());
  EXPECT_FALSE(d.has_steps());  // not a training job's field
  const proto::JobDetails back = parse_details_json(details_json(d));
  ASSERT_EQ(back.workers_size(), 2);
  EXPECT_EQ(back.workers(1), long_id);  // sorted: "w-2" < "xxx..."
  EXPECT_EQ(back.workers(0), "w-2");
}

TEST(JobDetails, NonFiniteFiguresAreWrittenAsZero) {
  EXPECT_EQ(rounded(std::nan(""), 3), 0.0);
  EXPECT_EQ(rounded(1.23456, 1), 1.2);
  EXPECT_EQ(rounded(2.5, 0), 3.0);
}

}  // namespace
}  // namespace laof::service
