#pragma once
// The shared finite-difference gradient checker used by every op and block test.
//
// A check builds a fresh Graph from (store, params, buffers, inputs), runs `f` to get an output
// Var of any shape and forms the objective  J = sum_i R_i * out_i  with a fixed random R.
// Analytic gradients (one backward pass, seeded with R) are compared with central differences
//   dJ/dx ~ (J(x + eps) - J(x - eps)) / (2 eps)        (J accumulated in double)
// either element by element (ops, with inputs chosen away from kinks) or along random unit
// directions d (blocks, where a ReLU kink or pooling tie may fall inside a few steps):
//   <grad J, d>  ~  (J(theta + eps d) - J(theta - eps d)) / (2 eps)
// Pass iff |analytic - numeric| <= atol + rtol * max(|analytic|, |numeric|).
#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include "nn/graph.h"
#include "nn/params.h"
#include "nn/rng.h"

namespace laof::nn::testing {

using GraphFn = std::function<Var(Graph& g, const std::vector<Var>& inputs)>;

struct GradCheckOptions {
  float eps = 1e-2f;
  float rtol = 1e-2f;
  float atol = 1e-3f;
  int max_elements = 48;     // elementwise mode: elements checked per tensor (spread evenly)
  int directions = 0;        // > 0: directional mode with this many random directions
  bool check_inputs = true;  // check gradients of the inputs
  bool check_params = true;  // check gradients of the parameters
  Mode mode = Mode::kTrain;
  uint64_t seed = 7;
};

struct GradCheckCase {
  const ParamStore* store = nullptr;
  std::vector<float>* params = nullptr;  // perturbed in place, restored afterwards
  const std::vector<float>* buffers = nullptr;
  std::vector<Tensor> inputs;  // each becomes a leaf (perturbed in place, restored)
};

// Runs the check with gtest EXPECTs; returns the number of mismatches.
int grad_check(GradCheckCase c, const GraphFn& f, const GradCheckOptions& opt,
               const std::string& what);

// The two usual cases: an op whose operands are all leaves (no parameters), and a module of
// `store` with parameters and buffers initialised from seed 3.
int check_op(std::vector<Tensor> inputs, const GraphFn& f, const std::string& what,
             GradCheckOptions opt = {});
int check_module(ParamStore& store, std::vector<Tensor> inputs, const GraphFn& f,
                 const std::string& what, GradCheckOptions opt);

// Helpers for building inputs.
Tensor random_tensor(Shape s, uint64_t seed, float lo = -1.f, float hi = 1.f);
// Values uniform in [lo,hi] with |v| >= margin (away from a ReLU kink at 0).
Tensor away_from_zero(Shape s, uint64_t seed, float margin = 0.1f, float hi = 1.f);

}  // namespace laof::nn::testing
