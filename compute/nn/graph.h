#pragma once
// Graph: a reverse-mode autodiff tape for one micro-shard's forward and backward pass.
//
// A Graph is bound to a ParamStore and to the flat buffers of one computation:
//   params   (read-only)   parameter values, layout store.params
//   grads    (nullable)    gradient accumulator, same layout; null means "no gradients"
//   buffers  (read-only)   persistent non-gradient state, layout store.buffers
//   stats    (nullable)    this shard's statistics output, layout store.stats (zeroed by caller)
// Ops (nn/ops/*.h) are free functions `Var op(Graph&, Var...)` that compute their output
// eagerly and record a backward closure. backward(loss) runs the closures in reverse order;
// each closure reads the output's gradient and ACCUMULATES into its inputs' gradients.
// Gradients of parameters are views into `grads`, so after backward the shard's gradient is
// already in flat form. One Graph is used by one thread; different shards use different Graphs.
#include <cstdint>
#include <functional>
#include <vector>

#include "nn/params.h"
#include "nn/tensor.h"

namespace laof::nn {

struct Var {
  int id = -1;
  bool valid() const { return id >= 0; }
};

enum class Mode { kTrain, kEval };

class Graph {
 public:
  using Backward = std::function<void(Graph&, Var self)>;

  Graph(const ParamStore& store, const float* params, float* grads, const float* buffers,
        float* stats, Mode mode);
  Graph(const Graph&) = delete;
  Graph& operator=(const Graph&) = delete;

  const ParamStore& store() const { return store_; }
  bool training() const { return mode_ == Mode::kTrain; }
  bool grad_enabled() const { return grads_ != nullptr; }

  Var constant(Tensor t);  // an input that needs no gradient
  Var leaf(Tensor t);      // an input whose gradient is wanted (grad(v) after backward)
  Var param(ParamId id);   // view of a parameter slot; gradient goes into the grads buffer

  const float* buffer(BufferId id) const;
  float* stat(StatId id);  // nullptr when the graph collects no statistics

  const Tensor& value(Var v) const;
  bool requires_grad(Var v) const;
  // Gradient of v: allocated (zeros) on first call; for params a view into `grads`.
  Tensor& grad(Var v);
  bool has_grad(Var v) const;
  // For a backward closure that adds into EVERY element of v's gradient: the gradient, and
  // *fresh = true when it did not exist yet, in which case it is allocated uninitialised and
  // the closure must store 0.f + value instead of adding (add_into below): bit for bit what
  // adding into zeros gives (0 + -0 is +0), without the zero-fill and the read.
  Tensor& grad_to_add(Var v, bool* fresh);

  // Records an op's output. If requires_grad, `backward(graph, self)` is called during
  // backward() when the output received a gradient (read it with grad(self)).
  Var record(Tensor value, bool requires_grad, Backward backward);
  bool any_requires_grad(std::initializer_list<Var> vars) const;

  // Seeds d(loss)/d(loss) = scale (loss must hold one element) and runs the tape in reverse.
  void backward(Var loss, float scale = 1.f);
  // Seeds d(objective)/d(out) = seed (same shape as out) and runs the tape in reverse.
  void backward(Var out, const Tensor& seed);

 private:
  struct Node {
    Tensor value;
    Tensor grad;
    bool requires_grad = false;
    bool grad_is_view = false;
    Backward backward;
  };
  Node& node(Var v);
  void run_tape();
  const Node& node(Var v) const;

  const ParamStore& store_;
  const float* params_;
  float* grads_;
  const float* buffers_;
  float* stats_;
  Mode mode_;
  std::vector<Node> nodes_;
};

// dst[i] += value(i) for i in [0, n), or dst[i] = 0.f + value(i) when fresh (grad_to_add).
template <class Value>
inline void add_into(float* dst, bool fresh, int64_t n, const Value& value) {
  if (fresh) {
    for (int64_t i = 0; i < n; ++i) dst[i] = 0.f + value(i);
  } else {
    for (int64_t i = 0; i < n; ++i) dst[i] += value(i);
  }
}

}  // namespace laof::nn
