// The coordinator's test-only fault settings (coordinator/test_faults.h): off unless set, each
// entry parsed, malformed text refused with the variable and the entry named.
#include "coordinator/test_faults.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace laof::service {
namespace {

TEST(CoordinatorTestFaults, EmptyTextMeansNoFault) {
  const CoordinatorTestFaults f = parse_coordinator_test_faults("");
  EXPECT_FALSE(f.any());
  EXPECT_EQ(f.fail_send_every, 0);
  EXPECT_EQ(f.slow_last_result.count(), 0);
}

TEST(CoordinatorTestFaults, EntriesAreParsedAloneAndTogether) {
  EXPECT_EQ(parse_coordinator_test_faults("fail_send:7").fail_send_every, 7);
  EXPECT_EQ(parse_coordinator_test_faults("slow_last_result:4000").slow_last_result.count(), 4000);
  const CoordinatorTestFaults both =
      parse_coordinator_test_faults("slow_last_result:250,fail_send:31");
  EXPECT_TRUE(both.any());
  EXPECT_EQ(both.fail_send_every, 31);
  EXPECT_EQ(both.slow_last_result.count(), 250);
}

TEST(CoordinatorTestFaults, MalformedTextThrowsNamingTheVariableAndTheEntry) {
  for (const std::string bad :
       {"fail_send", "fail_send:", "fail_send:0", "fail_send:-3", "fail_send:2x",
        "slow_last_result:1e3", "hang", ",fail_send:2", "fail_send:1234567890123"}) {
    try {
      parse_coordinator_test_faults(bad);
      ADD_FAILURE() << "'" << bad << "' accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(kCoordinatorFaultEnv), std::string::npos) << what;
      EXPECT_NE(what.find("'" + bad + "'"), std::string::npos) << what;
    }
  }
}

}  // namespace
}  // namespace laof::service
