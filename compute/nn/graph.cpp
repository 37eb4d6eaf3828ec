#include "nn/graph.h"

#include <stdexcept>
#include <string>

namespace laof::nn {

Graph::Graph(const ParamStore& store, const float* params, float* grads, const float* buffers,
             float* stats, Mode mode)
    : store_(store), params_(params), grads_(grads), buffers_(buffers), stats_(stats), mode_(mode) {
  nodes_.reserve(256);
}

Graph::Node& Graph::node(Var v) {
  if (v.id < 0 || v.id >= static_cast<int>(nodes_.size()))
    throw std::out_of_range("Graph: invalid Var " + std::to_string(v.id));
  return nodes_[static_cast<size_t>(v.id)];
}
const Graph::Node& Graph::node(Var v) const {
  return const_cast<Graph*>(this)->node(v);
}

Var Graph::constant(Tensor t) {
  return record(std::move(t), false, nullptr);
}

Var Graph::leaf(Tensor t) {
  Node n;
  n.value = std::move(t);
  n.requires_grad = true;
  nodes_.push_back(std::move(n));
  return Var{static_cast<int>(nodes_.size()) - 1};
}

Var Graph::param(ParamId id) {
  const Slot& s = store_.params.slot(id);
  Node n;
  // The tape never writes to a value, so viewing the const parameter buffer is safe.
  n.value = Tensor::view(const_cast<float*>(params_ + s.offset), s.shape);
  if (grads_ != nullptr) {
    n.requires_grad = true;
    n.grad_is_view = true;
    n.grad = Tensor::view(grads_ + s.offset, s.shape);
  }
  nodes_.push_back(std::move(n));
  return Var{static_cast<int>(nodes_.size()) - 1};
}

const float* Graph::buffer(BufferId id) const {
  return buffers_ + store_.buffers.slot(id).offset;
}

float* Graph::stat(StatId id) {
  return stats_ == nullptr ? nullptr : stats_ + store_.stats.slot(id).offset;
}

const Tensor& Graph::value(Var v) const {
  return node(v).value;
}
bool Graph::requires_grad(Var v) const {
  return node(v).requires_grad;
}

Tensor& Graph::grad(Var v) {
  Node& n = node(v);
  if (!n.grad.defined()) n.grad = Tensor::zeros(n.value.shape());
  return n.grad;
}

Tensor& Graph::grad_to_add(Var v, bool* fresh) {
  Node& n = node(v);
  *fresh = !n.grad.defined();
  if (*fresh) n.grad = Tensor::empty(n.value.shape());
  return n.grad;
}

bool Graph::has_grad(Var v) const {
  return node(v).grad.defined();
}

Var Graph::record(Tensor value, bool requires_grad, Backward backward) {
  Node n;
  n.value = std::move(value);
  n.requires_grad = requires_grad;
  if (n.requires_grad) n.backward = std::move(backward);
  nodes_.push_back(std::move(n));
  return Var{static_cast<int>(nodes_.size()) - 1};
}

bool Graph::any_requires_grad(std::initializer_list<Var> vars) const {
  for (Var v : vars)
    if (v.valid() && node(v).requires_grad) return true;
  return false;
}

void Graph::backward(Var loss, float scale) {
  Node& l = node(loss);
  if (l.value.size() != 1)
    throw std::invalid_argument("Graph::backward: loss must be a scalar, got shape " +
                                to_string(l.value.shape()));
  if (!l.requires_grad) return;  // nothing depends on a parameter or leaf
  grad(loss)[0] += scale;
  run_tape();
}

void Graph::backward(Var out, const Tensor& seed) {
  Node& o = node(out);
  check_shape(seed, o.value.shape(), "Graph::backward seed");
  if (!o.requires_grad) return;
  Tensor& gr = grad(out);
  for (int64_t i = 0; i < gr.size(); ++i) gr[i] += seed[i];
  run_tape();
}

void Graph::run_tape() {
  for (int i = static_cast<int>(nodes_.size()) - 1; i >= 0; --i) {
    Node& n = nodes_[static_cast<size_t>(i)];
    if (n.backward && n.grad.defined()) n.backward(*this, Var{i});
  }
}

}  // namespace laof::nn
