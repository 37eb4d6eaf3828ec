// Worker admission by numerics fingerprint (issue 14 defect 5): who is refused, and why.
#include "coordinator/admission.h"

#include <gtest/gtest.h>

#include "transport/wire.h"

namespace laof::service {
namespace {

const std::string kA(64, 'a'), kB(64, 'b');

TEST(AdmissionFingerprint, OnlyTheReferenceOrAnyIsAdmitted) {
  EXPECT_EQ(admission_refusal(kA, kA), "");
  EXPECT_EQ(admission_refusal(kAnyFingerprint, kB), "");
  EXPECT_EQ(admission_refusal(kAnyFingerprint, ""), "");
  const std::string r = admission_refusal(kA, kB);
  EXPECT_NE(r.find(kA), std::string::npos) << r;  // names both fingerprints
  EXPECT_NE(r.find(kB), std::string::npos) << r;
  const std::string none = admission_refusal(kA, "");
  EXPECT_NE(none.find("no numerics fingerprint"), std::string::npos) << none;
}

TEST(AdmissionFingerprint, TheOptionTakesAnyOrSixtyFourHexDigits) {
  EXPECT_EQ(parse_fingerprint_option("any"), "any");
  EXPECT_EQ(parse_fingerprint_option(std::string(64, 'A')), kA);
  EXPECT_THROW(parse_fingerprint_option(""), std::invalid_argument);
  EXPECT_THROW(parse_fingerprint_option(std::string(63, 'a')), std::invalid_argument);
  EXPECT_THROW(parse_fingerprint_option(std::string(64, 'g')), std::invalid_argument);
}

TEST(AdmissionFingerprint, AWorkerStatusWithAMalformedFingerprintIsInvalid) {
  WorkerStatusMsg m;
  m.worker_id = "w1";
  m.threads = 1;
  EXPECT_EQ(validate(m), "");  // none announced: valid, refused by admission_refusal
  m.numerics_fingerprint = kA;
  EXPECT_EQ(validate(m), "");
  m.numerics_fingerprint = "abc";
  EXPECT_NE(validate(m), "");
  m.numerics_fingerprint = std::string(64, 'Z');
  EXPECT_NE(validate(m), "");
}

}  // namespace
}  // namespace laof::service
