// Job specs: positions in errors, defaults, the rules for labels, the example specs.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "jobs/job_spec.h"
#include "jobs/ppo.h"
#include "jobs/run.h"

namespace laof::jobs {
namespace {

std::string error_of(const std::string& text) {
  try {
    training_setup(parse_spec(text, "job.textproto"));
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(JobSpec, ParseErrorsNameFileLineAndColumn) {
  const std::string e = error_of("name: \"x\"\ntraining {\n  steps: \"ten\"\n}\n");
  EXPECT_EQ(e.rfind("job.textproto:3:10:", 0), 0u) << e;
  const std::string u = error_of("training { nosuch: 1 }");
  EXPECT_EQ(u.rfind("job.textproto:1:18:", 0), 0u) << u;
  EXPECT_NE(u.find("nosuch"), std::string::npos) << u;
}

TEST(JobSpec, DefaultsAreThePapers) {
  const TrainingSetup s = training_setup(
      parse_spec("training { data { dataset_dir: \"d\" } steps: 10 model { method: \"laof\" } }"));
  EXPECT_EQ(s.model.latent_dim(), 128);
  EXPECT_FLOAT_EQ(s.model.vq.decay, 0.999f);
  EXPECT_FLOAT_EQ(s.model.kl_weight, 1e-6f);
  EXPECT_FLOAT_EQ(s.train.schedule.base_lr, 3e-4f);
  EXPECT_FLOAT_EQ(s.train.clip_norm, 2.f);
  EXPECT_EQ(s.data.flow_field, "obs_sam");
  EXPECT_DOUBLE_EQ(s.action_ratio, 0.01);
  EXPECT_EQ(s.decoder.episodes, 100);      // rollouts: a standard error of ~std / 10
  EXPECT_EQ(s.probe.cfg.epochs, 3);        // the authors' probe: 3 epochs ...
  EXPECT_EQ(s.probe.cfg.min_steps, 1500);  // ... of at least 1,500 steps
  EXPECT_EQ(s.probe.fit_windows, 16384);
  EXPECT_EQ(s.probe.samples, 0);  // every test window is scored
  EXPECT_FLOAT_EQ(s.model.vq.restart, 0.1f);
  const TrainingSetup sup = training_setup(parse_spec(
      "training { data { dataset_dir: \"d\" } steps: 10 model { method: \"supervised\" } }"));
  EXPECT_DOUBLE_EQ(sup.action_ratio, 1.0);  // the ceiling sees every true action
  EXPECT_FLOAT_EQ(s.distill.schedule.base_lr, 2e-4f);
  const TrainingSetup lapo = training_setup(
      parse_spec("training { data { dataset_dir: \"d\" } steps: 10 model { method: \"lapo\" } }"));
  EXPECT_EQ(lapo.data.flow_field, "");  // no flow loss: the dataset needs no flow
}

TEST(JobSpec, LabelsRules) {
  const std::string d = "data { dataset_dir: \"d\" } steps: 10 ";
  EXPECT_NE(error_of("training { " + d + "model { method: \"laof_action\" } action_ratio: 0 }")
                .find("action_ratio must be > 0"),
            std::string::npos);
  EXPECT_NE(error_of("training { " + d + "action_ratio: 1.5 }").find("action_ratio"),
            std::string::npos);
  EXPECT_NE(error_of("training { data { synthetic: \"rolling_noise\" } steps: 5 "
                     "model { method: \"laom_action\" } }")
                .find("no labelled split"),
            std::string::npos);
  EXPECT_EQ(error_of("training { " + d + "model { method: \"laof_action\" } action_ratio: 0.02 }"),
            "");
  EXPECT_NE(error_of("training { " + d + "model { latent: \"other\" } }").find("latent"),
            std::string::npos);
  EXPECT_NE(error_of("training { " + d + "optim { clip_norm: nan } }").find("optim.clip_norm"),
            std::string::npos);
  EXPECT_NE(error_of("training { " + d + "optim { weight_decay: inf } }").find("finite"),
            std::string::npos);
  // A pooled flow target must tile the image; the model says so when it is built.
  const TrainingSetup pooled =
      training_setup(parse_spec("training { " + d + "model { flow_pool: 3 image_size: 64 } }"));
  EXPECT_THROW(methods::LatentActionModel{pooled.model}, std::invalid_argument);
}

TEST(JobSpec, ResolvedSpecRoundTrips) {
  const proto::JobSpec spec = parse_spec(
      "name: \"r\" training { data { dataset_dir: \"d\" } steps: 7 model { method: \"como\" } }");
  const TrainingSetup s = training_setup(spec);
  const proto::JobSpec r = resolved_spec(spec, s);
  const TrainingSetup again = training_setup(parse_spec(spec_text(r)));
  EXPECT_EQ(spec_text(resolved_spec(r, again)), spec_text(r));
  EXPECT_EQ(r.training().model().impala_channels_size(), 3);
  EXPECT_EQ(r.training().probe().steps(), 1500);
}

// The transformer backbone (issue 18): its defaults, the resolved spec carrying its shape
// (and a CNN run's resolved spec without one), and clear errors for shapes that cannot work.
TEST(JobSpec, TransformerBackboneDefaultsAndErrors) {
  const std::string d = "data { dataset_dir: \"d\" } steps: 10 ";
  const proto::JobSpec spec = parse_spec("name: \"t\" training { " + d +
                                         "model { image_size: 32 backbone: \"st_transformer\" "
                                         "transformer { dim: 32 } } }");
  const TrainingSetup s = training_setup(spec);
  EXPECT_EQ(s.model.backbone, methods::Backbone::kStTransformer);
  EXPECT_EQ(s.model.transformer.patch, 8);
  EXPECT_EQ(s.model.transformer.dim, 32);
  EXPECT_EQ(s.model.transformer.heads, 4);
  EXPECT_EQ(s.model.transformer.depth, 2);
  EXPECT_EQ(s.model.transformer.mlp_hidden, 64);  // 2 dim
  const proto::JobSpec r = resolved_spec(spec, s);
  EXPECT_EQ(r.training().model().backbone(), "st_transformer");
  EXPECT_EQ(r.training().model().transformer().mlp_hidden(), 64);
  const TrainingSetup again = training_setup(parse_spec(spec_text(r)));
  EXPECT_EQ(spec_text(resolved_spec(r, again)), spec_text(r));
  const proto::JobSpec cnn = parse_spec("training { " + d + "}");
  const proto::JobSpec rc = resolved_spec(cnn, training_setup(cnn));
  EXPECT_EQ(rc.training().model().backbone(), "");
  EXPECT_FALSE(rc.training().model().has_transformer());
  auto err = [&](const std::string& model) { return error_of("training { " + d + model + " }"); };
  EXPECT_NE(err("model { backbone: \"vit\" }").find("model.backbone 'vit' is unknown"),
            std::string::npos);
  EXPECT_NE(err("model { image_size: 32 backbone: \"st_transformer\" transformer { patch: 5 } }")
                .find("model.transformer.patch 5 must be >= 1 and divide model.image_size 32"),
            std::string::npos);
  EXPECT_NE(err("model { backbone: \"st_transformer\" transformer { dim: 30 heads: 4 } }")
                .find("heads 4 must be >= 1 and divide model.transformer.dim 30"),
            std::string::npos);
  EXPECT_NE(err("model { transformer { dim: 32 } }").find("model.backbone is 'impala'"),
            std::string::npos);
  EXPECT_NE(err("model { method: \"laof_ae\" backbone: \"st_transformer\" }")
                .find("reads one flow image"),
            std::string::npos);
}

TEST(JobSpec, EvaluationJobsCarryACheckedTrainingSpec) {
  const std::string t =
      "training { data { dataset_dir: \"d\" } steps: 5 model { method: \"laof\" } }";
  const proto::JobSpec ok = parse_spec("name: \"e\" evaluation { " + t +
                                       " checkpoint: \"c.safetensors\" out_dir: \"o\" }");
  EXPECT_STREQ(job_kind(ok), "evaluation");
  const proto::JobSpec inner = evaluation_training_spec(ok);
  EXPECT_EQ(inner.name(), "e");
  EXPECT_EQ(inner.training().steps(), 5);
  proto::JobSpec o = ok;
  apply_overrides(o, {"checkpoint=x", "training.steps=9"});
  EXPECT_EQ(o.evaluation().checkpoint(), "x");
  EXPECT_EQ(o.evaluation().training().steps(), 9);
  auto fails = [](const std::string& text, const std::string& needle) {
    try {
      evaluation_training_spec(parse_spec(text));
    } catch (const std::invalid_argument& e) {
      return std::string(e.what()).find(needle) != std::string::npos;
    }
    return false;
  };
  EXPECT_TRUE(fails("evaluation { " + t + " out_dir: \"o\" }", "checkpoint"));
  EXPECT_TRUE(fails("evaluation { " + t + " checkpoint: \"c\" }", "out_dir"));
  EXPECT_TRUE(
      fails("evaluation { training { steps: 5 data { synthetic: \"rolling_noise\" } } "
            "checkpoint: \"c\" out_dir: \"o\" }",
            "dataset_dir"));
  EXPECT_TRUE(fails("training { " + t.substr(11), "not an evaluation job"));
}

std::string read_text(const std::filesystem::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(JobSpec, OverridingTheMethodNamesTheRunAfterIt) {
  const proto::JobSpec task = parse_spec(
      "name: \"fish16\" training { data { dataset_dir: \"d\" } steps: 5 model { method: "
      "\"laof\" } }");
  proto::JobSpec s = task;
  apply_overrides(s, {"model.method=lapo", "seed=2"});
  EXPECT_EQ(s.name(), "fish16-lapo");
  EXPECT_EQ(s.training().model().method(), "lapo");
  s = task;  // the last method counts
  apply_overrides(s, {"model.method=lapo", "model.method=como"});
  EXPECT_EQ(s.name(), "fish16-como");
  s = task;  // a name given with the overrides wins, before or after the method
  apply_overrides(s, {"name=mine", "model.method=lapo"});
  EXPECT_EQ(s.name(), "mine");
  s = task;
  apply_overrides(s, {"model.method=lapo", "name=mine"});
  EXPECT_EQ(s.name(), "mine");
  s = task;  // other overrides leave the name alone
  apply_overrides(s, {"seed=3", "model.flow_pool=1"});
  EXPECT_EQ(s.name(), "fish16");
  s = task;  // so does a separate call without the method
  apply_overrides(s, {"model.method=lapo"});
  apply_overrides(s, {"steps=9"});
  EXPECT_EQ(s.name(), "fish16-lapo");
  proto::JobSpec unnamed = parse_spec("training { steps: 5 }");
  apply_overrides(unnamed, {"model.method=lapo"});
  EXPECT_EQ(unnamed.name(), "");
  proto::JobSpec eval = parse_spec(
      "name: \"e\" evaluation { training { steps: 5 model { method: \"laof\" } } checkpoint: "
      "\"c\" out_dir: \"o\" }");
  apply_overrides(eval, {"training.model.method=lapo"});
  EXPECT_EQ(eval.name(), "e-lapo");
  EXPECT_EQ(eval.evaluation().training().model().method(), "lapo");
}

// deploy/jobs holds one spec per task and image size, <task><size>.textproto, named after both;
// every method runs from it by override, under its own name.
TEST(JobSpec, EveryTaskSpecServesEveryMethod) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(LAOF_EXAMPLE_JOBS)) {
    const std::string stem = e.path().stem().string();
    if (e.path().extension() != ".textproto" || stem.find('-') != std::string::npos) continue;
    const proto::JobSpec spec = parse_spec(read_text(e.path()), e.path().string());
    if (!spec.has_training()) continue;
    EXPECT_EQ(spec.name(), stem) << e.path();
    for (const std::string m : {"lapo", "laof", "como", "laom_action", "laof_action"}) {
      proto::JobSpec s = spec;
      apply_overrides(s, {"model.method=" + m});
      EXPECT_EQ(s.name(), stem + "-" + m) << e.path();
      EXPECT_NO_THROW(training_setup(s)) << e.path() << " " << m;
    }
    ++n;
  }
  EXPECT_GE(n, 9);  // fish, chase, heist, leap, reach at 16 px; fish, chase, heist, leap at 32
  // The fish variants are overrides of the task spec.
  proto::JobSpec pool = parse_spec(read_text(std::string(LAOF_EXAMPLE_JOBS) + "/fish16.textproto"));
  apply_overrides(
      pool, {"model.method=laof_action", "model.flow_pool=1", "name=fish16-laof_action-pool"});
  EXPECT_EQ(pool.name(), "fish16-laof_action-pool");
  EXPECT_EQ(training_setup(pool).model.flow_pool, 1);
  for (const std::string m :
       {"como_flow", "laof_ae", "laof_flowfdm", "laof_only_z", "laof_only_zs"}) {
    proto::JobSpec s = parse_spec(read_text(std::string(LAOF_EXAMPLE_JOBS) + "/fish16.textproto"));
    apply_overrides(s, {"model.method=" + m});
    EXPECT_NO_THROW(training_setup(s)) << m;
  }
}

TEST(JobSpec, EveryExampleSpecIsValid) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(LAOF_EXAMPLE_JOBS)) {
    if (e.path().extension() != ".textproto") continue;
    const proto::JobSpec spec = parse_spec(read_text(e.path()), e.path().string());
    if (spec.has_training()) {
      EXPECT_NO_THROW(training_setup(spec)) << e.path();
    }
    if (spec.has_ppo()) {
      EXPECT_NO_THROW(ppo_config(spec)) << e.path();
    }
    ++n;
  }
  EXPECT_GE(n, 4);
}

// A submitted spec's paths are made absolute (`laof submit`), for every kind: the coordinator
// and the workers resolve them in the shared filesystem, not in their own working directory.
TEST(JobSpec, SubmittedPathsAreMadeAbsoluteForEveryKind) {
  const std::string cwd = std::filesystem::current_path().string();
  proto::JobSpec p = parse_spec(
      "ppo { training { data { dataset_dir: \"d/x\" } out_dir: \"r\" } policy_checkpoint: "
      "\"p.safetensors\" }");
  make_paths_absolute(p);
  EXPECT_EQ(p.ppo().training().data().dataset_dir(), cwd + "/d/x");
  EXPECT_EQ(p.ppo().training().out_dir(), cwd + "/r");
  EXPECT_EQ(p.ppo().policy_checkpoint(), cwd + "/p.safetensors");
  proto::JobSpec f = parse_spec("features { dataset_dir: \"./d\" onnx: \"e.onnx\" }");
  make_paths_absolute(f);
  EXPECT_EQ(f.features().dataset_dir(), cwd + "/d");
  EXPECT_EQ(f.features().onnx(), cwd + "/e.onnx");
  apply_overrides(f, {"batch=7"});  // the kind's fields take overrides by their own names
  EXPECT_EQ(f.features().batch(), 7);
  EXPECT_STREQ(job_kind(f), "features");
  proto::JobSpec none = parse_spec("ppo { }");
  make_paths_absolute(none);
  EXPECT_EQ(none.ppo().policy_checkpoint(), "") << "empty paths stay empty";
}

}  // namespace
}  // namespace laof::jobs
