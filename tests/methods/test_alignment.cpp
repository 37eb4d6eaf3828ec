// The flat buffers' addresses must not change results: a worker's heap differs from the
// coordinator's and from a local run's, so a kernel whose summation order depends on where a
// parameter or gradient buffer starts breaks the determinism contract (DEVELOPERS.md).
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "methods/latent_action_model.h"
#include "methods/synthetic.h"
#include "nn/graph.h"

namespace laof {
namespace {

struct Placed {  // `n` floats starting `shift` floats past a 64-byte boundary
  Placed(size_t n, size_t shift) : raw(n + 32, 0.f) {
    auto base = reinterpret_cast<uintptr_t>(raw.data());
    const size_t skip = ((64 - base % 64) % 64) / sizeof(float) + shift;
    p = raw.data() + skip;
  }
  std::vector<float> raw;
  float* p;
};

TEST(Alignment, ShardGradientDoesNotDependOnBufferAddresses) {
  struct Case {
    methods::Method m;
    methods::Latent latent;
  };
  for (const Case c : {Case{methods::Method::kLapo, methods::Latent::kVq},
                       Case{methods::Method::kLaof, methods::Latent::kVq},
                       Case{methods::Method::kLaofAction, methods::Latent::kVq},
                       Case{methods::Method::kLaof, methods::Latent::kGaussian}}) {
    const methods::Method m = c.m;
    methods::ModelConfig mc;
    mc.method = m;
    mc.latent = c.latent;
    mc.action_ratio = 0.1f;
    mc.image_size = 16;
    mc.impala_channels = {8, 16, 16};
    mc.impala_features = 128;
    mc.unet_base = 8;
    methods::LatentActionModel model(mc);
    const nn::ParamStore& st = model.store();
    const std::vector<float> p0 = st.init_params(3), b0 = st.init_buffers(3);
    methods::Batch batch = methods::rolling_noise(16, 5)(0, 0, 8);
    batch.labelled = m == methods::Method::kLaofAction;
    std::vector<float> ref;
    for (size_t shift : {0u, 1u, 4u, 7u, 8u, 13u}) {
      Placed p(p0.size(), shift), g(p0.size(), (shift * 3) % 16), b(b0.size(), shift),
          s(static_cast<size_t>(st.stats.total()), (shift + 5) % 16);
      std::memcpy(p.p, p0.data(), p0.size() * sizeof(float));
      std::memcpy(b.p, b0.data(), b0.size() * sizeof(float));
      nn::Graph gr(st, p.p, g.p, b.p, s.p, nn::Mode::kTrain);
      nn::CounterRng noise(9, {1});
      methods::LossTerms t = model.loss(gr, batch, &noise);
      gr.backward(t.total, 0.25f);
      std::vector<float> out(g.p, g.p + p0.size());
      out.insert(out.end(), s.p, s.p + st.stats.total());
      if (ref.empty()) {
        ref = out;
        continue;
      }
      size_t first = ref.size();
      for (size_t i = 0; i < ref.size(); ++i)
        if (std::memcmp(&ref[i], &out[i], sizeof(float)) != 0) {
          first = i;
          break;
        }
      std::string where = "stats";
      for (int id = 0; id < st.params.count(); ++id) {
        const nn::Slot& sl = st.params.slot(id);
        if (static_cast<int64_t>(first) >= sl.offset &&
            static_cast<int64_t>(first) < sl.offset + sl.size)
          where = sl.name;
      }
      EXPECT_EQ(first, ref.size())
          << methods::method_name(m) << ": shift " << shift << " (" << where << ")"
          << " changes gradient/stat element " << first << " of " << ref.size() << " ("
          << ref[first] << " vs " << out[first] << ")";
    }
  }
}

}  // namespace
}  // namespace laof
