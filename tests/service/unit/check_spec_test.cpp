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

// Behaviour cloning (model.method bc) has no stage 1 for the pipeline to distribute; it runs
// in `laof train` only, and the service says so by name, for training and evaluation jobs.
TEST(CheckSpec, BehaviourCloningIsRefusedNamingTheMethod) {
  const std::string training =
      "data { dataset_dir: \"/data/fish32\" } model { method: \"bc\" image_size: 32 } "
      "distill { steps: 10 }";
  EXPECT_NE(refusal("training { " + training + " out_dir: \"/runs/bc\" }")
                .find("model.method bc is not run by the service"),
            std::string::npos);
  EXPECT_NE(refusal("evaluation { checkpoint: \"/runs/x/final.safetensors\" out_dir: "
                    "\"/runs/bc\" training { " +
                    training + " } }")
                .find("model.method bc is not run by the service"),
            std::string::npos);
  // The same spec with another method is accepted.
  EXPECT_EQ(refusal("training { data { dataset_dir: \"/data/fish32\" } model { method: \"lapo\" "
                    "image_size: 32 } steps: 10 distill { steps: 10 } out_dir: \"/runs/bc\" }"),
            "");
}

// PPO jobs run in `laof train` only for now: refused by name, not as a spec without a kind.
TEST(CheckSpec, PpoJobsAreRefusedNamingTheKind) {
  EXPECT_NE(refusal("ppo { training { data { dataset_dir: \"/data/chase32\" } model { method: "
                    "\"lapo\" image_size: 32 } } env_steps: 1000 }")
                .find("ppo jobs are not run by the service yet"),
            std::string::npos);
}

}  // namespace
}  // namespace laof::service
