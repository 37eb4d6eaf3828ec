// Stage-1 losses of every method: weighting by hand, gradients by finite differences.
#include <gtest/gtest.h>

#include <cmath>
#include <utility>

#include "common/gradcheck.h"
#include "methods/latent_action_model.h"
#include "nn/rng.h"

namespace laof::methods {
namespace {
using nn::Tensor;

ModelConfig tiny(Method m) {
  ModelConfig c;
  c.method = m;
  c.image_size = 8;
  c.impala_channels = {3, 4};
  c.impala_features = 8;
  c.unet_base = 4;
  c.vq.num_codebooks = 2;
  c.vq.num_codes = 4;
  c.vq.code_dim = 2;
  c.vq.num_slots = 2;
  c.num_actions = 3;
  c.action_ratio = 0.25f;
  return c;
}

Batch tiny_batch(int n, bool labelled, uint64_t seed) {
  nn::CounterRng rng(seed, {1});
  Batch b;
  for (Tensor* t : {&b.obs_t, &b.obs_t1, &b.flow}) {
    *t = Tensor::empty({n, 3, 8, 8});
    for (int64_t i = 0; i < t->size(); ++i) (*t)[i] = rng.uniform() - 0.5f;
  }
  b.labelled = labelled;
  for (int i = 0; i < n; ++i) b.actions.push_back(static_cast<int>(rng.uniform_index(3)));
  return b;
}

LossTerms eval_loss(const LatentActionModel& m, const Batch& b, float* total) {
  std::vector<float> p = m.store().init_params(1), buf = m.store().init_buffers(1);
  nn::Graph g(m.store(), p.data(), nullptr, buf.data(), nullptr, nn::Mode::kEval);
  LossTerms t = m.loss(g, b);
  *total = g.value(t.total)[0];
  return t;
}

TEST(Methods, ParseAndTraits) {
  EXPECT_EQ(parse_method("laof_only_zs"), Method::kLaofOnlyZs);
  try {
    parse_method("lapoo");
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("laof_action"), std::string::npos);
  }
  EXPECT_TRUE(traits(Method::kComo).como_input);
  EXPECT_FALSE(traits(Method::kLaofOnlyZ).fdm);
  EXPECT_TRUE(traits(Method::kLaofAe).flow_input);
  ModelConfig bad = tiny(Method::kLaomAction);
  bad.action_ratio = 0.f;
  EXPECT_THROW(LatentActionModel{bad}, std::invalid_argument);
}

// total is the documented combination of the logged terms for every method and batch kind.
TEST(Methods, LossWeightsMatchTheTable) {
  const float r = 0.25f;
  for (Method m : {Method::kLapo, Method::kComo, Method::kLaof, Method::kComoFlow,
                   Method::kLaomAction, Method::kLaofAction, Method::kLaofFlowFdm,
                   Method::kLaofOnlyZ, Method::kLaofOnlyZs, Method::kLaofAe}) {
    LatentActionModel model(tiny(m));
    const MethodTraits t = traits(m);
    for (bool labelled : {false, true}) {
      float total = 0.f;
      LossTerms l = eval_loss(model, tiny_batch(4, labelled, 3), &total);
      const bool lab = t.action_decoder && labelled;
      float expect = l.vq;
      if (t.fdm) expect += l.fdm;
      if ((t.flow_decoder || t.fdm_predicts_flow) && !lab) expect += l.flow;
      if (lab) expect += l.action;
      if (t.action_decoder) expect *= lab ? r : 1.f - r;
      EXPECT_NEAR(total, expect, 1e-6f) << method_name(m) << (labelled ? " labelled" : "");
      EXPECT_GT(l.vq, 0.f) << method_name(m);
      if (t.fdm) {
        EXPECT_GT(l.fdm, 0.f) << method_name(m);
      }
      if (!lab && (t.flow_decoder || t.fdm_predicts_flow)) {
        EXPECT_GT(l.flow, 0.f) << method_name(m);
      }
      if (lab) {
        EXPECT_GT(l.action, 0.f) << method_name(m);
        EXPECT_EQ(l.flow, 0.f) << "labelled batches carry no flow term";
      }
    }
  }
}

// The whole stage-1 loss of representative methods against finite differences (directional).
TEST(Methods, FullLossGradients) {
  struct Case {
    Method m;
    Latent latent;
    bool labelled;
  };
  for (Case c : {Case{Method::kLaof, Latent::kVq, false}, Case{Method::kComo, Latent::kVq, false},
                 Case{Method::kLaofFlowFdm, Latent::kVq, false},
                 Case{Method::kLaofAction, Latent::kVq, true},
                 Case{Method::kLaofOnlyZs, Latent::kGaussian, false}}) {
    ModelConfig mc = tiny(c.m);
    mc.latent = c.latent;
    mc.kl_weight = 0.1f;  // large enough that the KL gradient is visible in the check
    LatentActionModel model(mc);
    std::vector<float> p = model.store().init_params(2), buf = model.store().init_buffers(2);
    const Batch b = tiny_batch(3, c.labelled, 5);
    nn::testing::GradCheckCase gc{&model.store(), &p, &buf, {}};
    nn::testing::GradCheckOptions o;
    o.directions = 4;
    o.eps = 3e-4f;
    o.check_inputs = false;
    o.mode = nn::Mode::kEval;  // VQ codes and BN statistics fixed: a smooth function of params
    const std::string what =
        std::string(method_name(c.m)) + (c.latent == Latent::kGaussian ? " gaussian" : "");
    EXPECT_EQ(
        0,
        nn::testing::grad_check(
            gc, [&](nn::Graph& g, const std::vector<nn::Var>&) { return model.loss(g, b).total; },
            o, what));
  }
}

// At action_ratio 1 (the authors' all-label script) every batch of an *_action method is
// labelled and carries every term with weight 1; the supervised ceiling has only the action
// loss, on every batch, and no codebook.
TEST(Methods, AllLabelsTrainEveryLossAndSupervisedOnlyTheAction) {
  for (Method m : {Method::kLaomAction, Method::kLaofAction}) {
    ModelConfig c = tiny(m);
    c.action_ratio = 1.f;
    LatentActionModel model(c);
    for (bool labelled : {false, true}) {
      float total = 0.f;
      LossTerms l = eval_loss(model, tiny_batch(4, labelled, 3), &total);
      EXPECT_GT(l.action, 0.f) << method_name(m);
      const float flow = m == Method::kLaofAction ? l.flow : 0.f;
      if (m == Method::kLaofAction) {
        EXPECT_GT(l.flow, 0.f);
      }
      EXPECT_NEAR(total, l.fdm + l.vq + flow + l.action, 1e-6f) << method_name(m);
    }
  }
  ModelConfig c = tiny(Method::kSupervised);
  c.action_ratio = 1.f;
  LatentActionModel sup(c);
  EXPECT_FALSE(sup.quantised());
  for (const nn::Slot& slot : sup.store().params.slots())
    EXPECT_TRUE(slot.name.rfind("idm", 0) == 0 || slot.name.rfind("action_dec", 0) == 0)
        << slot.name;
  float total = 0.f;
  LossTerms l = eval_loss(sup, tiny_batch(4, false, 3), &total);
  EXPECT_GT(l.action, 0.f);
  EXPECT_EQ(l.fdm, 0.f);
  EXPECT_EQ(l.vq, 0.f);
  EXPECT_NEAR(total, l.action, 1e-6f);
  EXPECT_TRUE(every_batch_labelled(traits(Method::kSupervised), 0.01));
  EXPECT_FALSE(every_batch_labelled(traits(Method::kLaofAction), 0.5));
  EXPECT_FALSE(every_batch_labelled(traits(Method::kLapo), 1.0));
}

// A module's initial weights depend only on the seed and its own slot names: LAOF has LAPO's
// IDM and FDM initialisation and LAOF-Action has LAOM-Action's action decoder bit for bit,
// although the flow decoder is registered before the action decoder. (Keyed by slot index,
// the flow decoder shifted the action decoder's init: the "100 % control" measured that.)
TEST(Methods, InitialWeightsDependOnlyOnTheSlotName) {
  int shared = 0;
  for (auto [a, b] : {std::pair{Method::kLapo, Method::kLaof},
                      std::pair{Method::kLaomAction, Method::kLaofAction}}) {
    LatentActionModel ma(tiny(a)), mb(tiny(b));
    const std::vector<float> pa = ma.store().init_params(5), pb = mb.store().init_params(5);
    for (const nn::Slot& s : ma.store().params.slots()) {
      const int j = mb.store().params.find(s.name);
      ASSERT_GE(j, 0) << s.name;
      const nn::Slot& t = mb.store().params.slot(j);
      for (int64_t i = 0; i < s.size; ++i)
        ASSERT_EQ(pa[static_cast<size_t>(s.offset + i)], pb[static_cast<size_t>(t.offset + i)])
            << s.name << " differs between " << method_name(a) << " and " << method_name(b);
      ++shared;
    }
    // ... while another seed gives other weights.
    EXPECT_NE(pa, ma.store().init_params(6));
  }
  EXPECT_GT(shared, 20);
}

}  // namespace
}  // namespace laof::methods
