// What the coordinator refuses at submission (coordinator/job_setup.h check_spec) before any
// task runs: here, the methods and job kinds the service does not run.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "coordinator/job_setup.h"
#include "jobs/job_spec.h"

namespace laof::service {
namespace {

std::string refusal(const std::string& text) {
  try {
    check_spec(jobs::parse_spec(text));
    return "";
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
}

// Behaviour cloning (model.method bc) has no stage 1: the service runs its stages 2-3 as an
// evaluation job without a checkpoint, into training.out_dir, which must be given (and
// absolute) like any job's with stages 2-3; an evaluation job for bc must not name a
// stage-1 checkpoint.
TEST(CheckSpec, BehaviourCloningNeedsAnOutDirAndNoCheckpoint) {
  const std::string training =
      "data { dataset_dir: \"/data/fish32\" } model { method: \"bc\" image_size: 32 } "
      "distill { steps: 10 }";
  EXPECT_EQ(refusal("training { " + training + " out_dir: \"/runs/bc\" }"), "");
  EXPECT_NE(refusal("training { " + training + " }").find("training.out_dir is required"),
            std::string::npos);
  EXPECT_EQ(refusal("evaluation { out_dir: \"/runs/bc\" training { " + training + " } }"), "");
  EXPECT_NE(refusal("evaluation { checkpoint: \"/runs/x/final.safetensors\" out_dir: "
                    "\"/runs/bc\" training { " +
                    training + " } }")
                .find("bc has no stage 1"),
            std::string::npos);
  // Another method still needs its checkpoint.
  EXPECT_NE(refusal("evaluation { out_dir: \"/runs/e\" training { data { dataset_dir: "
                    "\"/data/fish32\" } model { method: \"lapo\" image_size: 32 } steps: 10 "
                    "distill { steps: 10 } } }")
                .find("evaluation.checkpoint is empty"),
            std::string::npos);
}

// PPO jobs (issue 15): their fields are checked at submission, and their output directory,
// when given, must be absolute (the coordinator writes it; its working directory is nobody's).
TEST(CheckSpec, PpoJobsAreCheckedAtSubmission) {
  const std::string ok =
      "ppo { training { data { dataset_dir: \"/data/chase32\" } model { method: \"lapo\" "
      "image_size: 32 } } env_steps: 1000 }";
  EXPECT_EQ(refusal(ok), "");
  EXPECT_NE(refusal("ppo { training { data { dataset_dir: \"/data/chase32\" } out_dir: \"rel\" "
                    "model { method: \"lapo\" image_size: 32 } } }")
                .find("must be an absolute path"),
            std::string::npos);
  EXPECT_NE(refusal("ppo { training { data { dataset_dir: \"/d\" } model { method: \"lapo\" "
                    "image_size: 32 } } envs: -2 }")
                .find("envs must be positive"),
            std::string::npos);
  EXPECT_NE(refusal("ppo { training { data { synthetic: \"rolling_noise\" } model { method: "
                    "\"lapo\" image_size: 32 } } }")
                .find("dataset_dir is required"),
            std::string::npos);
}

}  // namespace
}  // namespace laof::service
