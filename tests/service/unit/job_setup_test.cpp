// The --out-root allow-list (coordinator/job_setup.h check_out_roots): which output
// directories a job may name, and what the refusal says.
#include "coordinator/job_setup.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <stdexcept>
#include <string>

#include "io/files.h"

namespace laof::service {
namespace {

namespace fs = std::filesystem;

class JobSetupOutRoots : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path().string() + "/laof-outroots-" + std::to_string(getpid()) + "-" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    io::make_dirs(dir_ + "/allowed/sub");
    io::make_dirs(dir_ + "/other");
  }
  void TearDown() override { fs::remove_all(dir_); }
  // The refusal's text, or "" when the spec is accepted.
  std::string refusal(const proto::JobSpec& spec) const {
    try {
      check_out_roots(spec, {dir_ + "/allowed"});
      return "";
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
  }
  static proto::JobSpec dataset(const std::string& out) {
    proto::JobSpec s;
    s.mutable_dataset()->set_out_dir(out);
    return s;
  }
  std::string dir_;
};

TEST_F(JobSetupOutRoots, WithoutRootsEveryOutputIsAccepted) {
  EXPECT_NO_THROW(check_out_roots(dataset("/anywhere/at/all"), {}));
  EXPECT_NO_THROW(check_out_roots(dataset("relative/too"), {}));
}

TEST_F(JobSetupOutRoots, OutputsAtOrBelowARootAreAccepted) {
  EXPECT_EQ(refusal(dataset(dir_ + "/allowed")), "");
  EXPECT_EQ(refusal(dataset(dir_ + "/allowed/")), "");
  EXPECT_EQ(refusal(dataset(dir_ + "/allowed/sub/not/yet/there")), "");
  EXPECT_EQ(refusal(dataset(dir_ + "/allowed/sub/../sub2")), "");  // stays inside
  proto::JobSpec training;                                         // writes only into --state
  training.mutable_training()->set_steps(1);
  EXPECT_EQ(refusal(training), "");
}

TEST_F(JobSetupOutRoots, AnOutputElsewhereIsRefusedNamingTheFieldThePathAndTheRoots) {
  const std::string out = dir_ + "/other/d";
  const std::string e = refusal(dataset(out));
  EXPECT_NE(e.find("dataset.out_dir"), std::string::npos) << e;
  EXPECT_NE(e.find("'" + out + "'"), std::string::npos) << e;
  EXPECT_NE(e.find("'" + dir_ + "/allowed'"), std::string::npos) << e;
  EXPECT_NE(e.find("--out-root"), std::string::npos) << e;
}

TEST_F(JobSetupOutRoots, EveryKindsOutputFieldIsChecked) {
  const std::string out = dir_ + "/other";
  proto::JobSpec flow, training, evaluation;
  flow.mutable_flow()->set_dataset_dir(out);
  training.mutable_training()->set_out_dir(out);
  evaluation.mutable_evaluation()->set_out_dir(out);
  EXPECT_NE(refusal(flow).find("flow.dataset_dir"), std::string::npos) << refusal(flow);
  EXPECT_NE(refusal(training).find("training.out_dir"), std::string::npos) << refusal(training);
  EXPECT_NE(refusal(evaluation).find("evaluation.out_dir"), std::string::npos)
      << refusal(evaluation);
  proto::JobSpec no_out;  // an evaluation must name its output directory
  no_out.mutable_evaluation();
  EXPECT_NE(refusal(no_out).find("evaluation.out_dir"), std::string::npos) << refusal(no_out);
}

TEST_F(JobSetupOutRoots, DotDotSiblingPrefixAndRelativePathsCannotEscape) {
  EXPECT_NE(refusal(dataset(dir_ + "/allowed/../other")), "");
  EXPECT_NE(refusal(dataset(dir_ + "/allowed/sub/../../other")), "");
  EXPECT_NE(refusal(dataset(dir_ + "/allowed-not")), "");  // a prefix is not a parent
  EXPECT_NE(refusal(dataset(dir_)), "");                   // the root's parent
  const std::string rel = refusal(dataset("allowed/sub"));
  EXPECT_NE(rel.find("not an absolute path"), std::string::npos) << rel;
}

TEST_F(JobSetupOutRoots, ASymlinkInsideARootThatLeavesItIsRefused) {
  fs::create_directory_symlink(dir_ + "/other", dir_ + "/allowed/out");
  fs::create_directory_symlink(dir_ + "/allowed/sub", dir_ + "/allowed/in");
  const std::string e = refusal(dataset(dir_ + "/allowed/out/d"));
  EXPECT_NE(e.find("symlink"), std::string::npos) << e;
  EXPECT_NE(e.find(dir_ + "/other/d"), std::string::npos) << e;
  EXPECT_EQ(refusal(dataset(dir_ + "/allowed/in/d")), "");  // a link that stays inside
}

TEST_F(JobSetupOutRoots, ARootThatIsASymlinkAcceptsItsOwnPaths) {
  fs::create_directory_symlink(dir_ + "/allowed", dir_ + "/link-root");
  EXPECT_NO_THROW(check_out_roots(dataset(dir_ + "/link-root/d"), {dir_ + "/link-root"}));
}

}  // namespace
}  // namespace laof::service
