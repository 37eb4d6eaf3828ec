#include "common/gradcheck.h"

#include <algorithm>
#include <cmath>

namespace laof::nn::testing {
namespace {

std::vector<float> empty_buf;

double objective(const GradCheckCase& c, const GraphFn& f, const Tensor& r, Mode mode) {
  std::vector<float> stats(static_cast<size_t>(c.store->stats.total()), 0.f);
  Graph g(*c.store, c.params->data(), nullptr, c.buffers ? c.buffers->data() : empty_buf.data(),
          stats.data(), mode);
  std::vector<Var> in;
  for (const Tensor& t : c.inputs) in.push_back(g.constant(t));
  const Tensor& out = g.value(f(g, in));
  double j = 0.0;
  for (int64_t i = 0; i < out.size(); ++i) j += static_cast<double>(r[i]) * out[i];
  return j;
}

bool close(double a, double n, const GradCheckOptions& o) {
  return std::abs(a - n) <= o.atol + o.rtol * std::max(std::abs(a), std::abs(n));
}

}  // namespace

Tensor random_tensor(Shape s, uint64_t seed, float lo, float hi) {
  Tensor t = Tensor::empty(std::move(s));
  CounterRng rng(seed, {11});
  for (int64_t i = 0; i < t.size(); ++i) t[i] = lo + (hi - lo) * rng.uniform();
  return t;
}

Tensor away_from_zero(Shape s, uint64_t seed, float margin, float hi) {
  Tensor t = Tensor::empty(std::move(s));
  CounterRng rng(seed, {12});
  for (int64_t i = 0; i < t.size(); ++i) {
    const float mag = margin + (hi - margin) * rng.uniform();
    t[i] = rng.uniform() < 0.5f ? -mag : mag;
  }
  return t;
}

int grad_check(GradCheckCase c, const GraphFn& f, const GradCheckOptions& opt,
               const std::string& what) {
  const ParamStore& store = *c.store;
  std::vector<float>& params = *c.params;
  // Analytic pass.
  std::vector<float> grads(params.size(), 0.f);
  std::vector<float> stats(static_cast<size_t>(store.stats.total()), 0.f);
  Graph g(store, params.data(), grads.data(), c.buffers ? c.buffers->data() : empty_buf.data(),
          stats.data(), opt.mode);
  std::vector<Var> in;
  for (const Tensor& t : c.inputs) in.push_back(g.leaf(t));
  Var out = f(g, in);
  const Tensor r = random_tensor(g.value(out).shape(), opt.seed + 1000);
  g.backward(out, r);
  std::vector<Tensor> in_grads;
  for (Var v : in)
    in_grads.push_back(g.has_grad(v) ? g.grad(v).clone() : Tensor::zeros(g.value(v).shape()));

  // The checked tensors: inputs and the whole parameter buffer.
  struct Target {
    std::string name;
    float* data;
    const float* grad;
    int64_t size;
  };
  std::vector<Target> targets;
  if (opt.check_inputs)
    for (size_t i = 0; i < c.inputs.size(); ++i)
      targets.push_back({"input" + std::to_string(i), c.inputs[i].data(), in_grads[i].data(),
                         c.inputs[i].size()});
  if (opt.check_params)
    for (const Slot& s : store.params.slots())
      targets.push_back({s.name, params.data() + s.offset, grads.data() + s.offset, s.size});

  int bad = 0;
  if (opt.directions <= 0) {
    for (const Target& t : targets) {
      const int64_t stride = std::max<int64_t>(1, t.size / std::max(1, opt.max_elements));
      for (int64_t i = 0; i < t.size; i += stride) {
        const float orig = t.data[i];
        t.data[i] = orig + opt.eps;
        const double jp = objective(c, f, r, opt.mode);
        t.data[i] = orig - opt.eps;
        const double jm = objective(c, f, r, opt.mode);
        t.data[i] = orig;
        const double num = (jp - jm) / (2.0 * opt.eps);
        if (!close(t.grad[i], num, opt)) {
          ++bad;
          ADD_FAILURE() << what << ": d/d " << t.name << "[" << i << "] analytic " << t.grad[i]
                        << " numeric " << num;
          if (bad > 10) return bad;
        }
      }
    }
    return bad;
  }
  CounterRng rng(opt.seed, {99});
  for (int k = 0; k < opt.directions; ++k) {
    // A random unit direction over all checked values: each value moves by about
    // eps / sqrt(total), so few ReLU kinks or pooling ties are crossed.
    std::vector<std::vector<float>> dirs;
    double norm2 = 0.0;
    for (const Target& t : targets) {
      std::vector<float> d(static_cast<size_t>(t.size));
      for (auto& e : d) {
        e = rng.normal();
        norm2 += static_cast<double>(e) * e;
      }
      dirs.push_back(std::move(d));
    }
    const float inv = static_cast<float>(1.0 / std::sqrt(norm2));
    double analytic = 0.0;
    for (size_t j = 0; j < targets.size(); ++j)
      for (int64_t i = 0; i < targets[j].size; ++i) {
        dirs[j][static_cast<size_t>(i)] *= inv;
        analytic += static_cast<double>(dirs[j][static_cast<size_t>(i)]) * targets[j].grad[i];
      }
    auto shift = [&](float s) {
      for (size_t j = 0; j < targets.size(); ++j)
        for (int64_t i = 0; i < targets[j].size; ++i)
          targets[j].data[i] += s * dirs[j][static_cast<size_t>(i)];
    };
    std::vector<std::vector<float>> saved;
    for (const Target& t : targets) saved.emplace_back(t.data, t.data + t.size);
    auto restore = [&] {
      for (size_t j = 0; j < targets.size(); ++j)
        std::copy(saved[j].begin(), saved[j].end(), targets[j].data);
    };
    shift(opt.eps);
    const double jp = objective(c, f, r, opt.mode);
    restore();
    shift(-opt.eps);
    const double jm = objective(c, f, r, opt.mode);
    restore();
    const double num = (jp - jm) / (2.0 * opt.eps);
    if (!close(analytic, num, opt)) {
      ++bad;
      ADD_FAILURE() << what << ": direction " << k << " analytic " << analytic << " numeric "
                    << num;
    }
  }
  return bad;
}

int check_op(std::vector<Tensor> inputs, const GraphFn& f, const std::string& what,
             GradCheckOptions opt) {
  static const ParamStore empty_store;
  static std::vector<float> no_params;
  GradCheckCase c{&empty_store, &no_params, nullptr, std::move(inputs)};
  return grad_check(c, f, opt, what);
}

int check_module(ParamStore& store, std::vector<Tensor> inputs, const GraphFn& f,
                 const std::string& what, GradCheckOptions opt) {
  std::vector<float> params = store.init_params(3);
  std::vector<float> buffers = store.init_buffers(3);
  GradCheckCase c{&store, &params, &buffers, std::move(inputs)};
  return grad_check(c, f, opt, what);
}

}  // namespace laof::nn::testing
