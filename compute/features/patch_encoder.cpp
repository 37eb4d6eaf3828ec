#include "features/patch_encoder.h"

#include <cmath>
#include <stdexcept>

#include "io/atomic_file.h"
#include "nn/rng.h"
#include "onnx.pb.h"

namespace laof::features {
namespace {

void add_dims(onnx::TensorShapeProto* shape, const std::vector<int64_t>& dims, bool batch) {
  if (batch) shape->add_dim()->set_dim_param("N");
  for (int64_t d : dims) shape->add_dim()->set_dim_value(d);
}

void value_info(onnx::ValueInfoProto* v, const std::string& name,
                const std::vector<int64_t>& dims) {
  v->set_name(name);
  onnx::TypeProto_Tensor* t = v->mutable_type()->mutable_tensor_type();
  t->set_elem_type(onnx::TensorProto::FLOAT);
  add_dims(t->mutable_shape(), dims, true);
}

void float_initializer(onnx::GraphProto* g, const std::string& name,
                       const std::vector<int64_t>& dims, const std::vector<float>& values) {
  onnx::TensorProto* t = g->add_initializer();
  t->set_name(name);
  t->set_data_type(onnx::TensorProto::FLOAT);
  for (int64_t d : dims) t->add_dims(d);
  for (float v : values) t->add_float_data(v);
}

void ints_attribute(onnx::NodeProto* n, const std::string& name, const std::vector<int64_t>& v) {
  onnx::AttributeProto* a = n->add_attribute();
  a->set_name(name);
  a->set_type(onnx::AttributeProto::INTS);
  for (int64_t x : v) a->add_ints(x);
}

}  // namespace

PatchEncoderWeights patch_encoder_weights(const PatchEncoderSpec& s) {
  if (s.image_size < 1 || s.patch < 1 || s.dim < 1 || s.image_size % s.patch != 0)
    throw std::invalid_argument("patch encoder: patch " + std::to_string(s.patch) +
                                " must be >= 1 and divide the image size " +
                                std::to_string(s.image_size) + ", dim " + std::to_string(s.dim) +
                                " must be >= 1");
  const int fan_in = 3 * s.patch * s.patch;
  const float bound = 1.f / std::sqrt(static_cast<float>(fan_in));
  nn::CounterRng rng(s.seed, {0x70617463ULL});  // "patc"
  PatchEncoderWeights w;
  w.w.resize(static_cast<size_t>(s.dim) * fan_in);
  w.b.resize(static_cast<size_t>(s.dim));
  for (float& v : w.w) v = bound * (2.f * rng.uniform() - 1.f);
  for (float& v : w.b) v = bound * (2.f * rng.uniform() - 1.f);
  return w;
}

PatchEncoderWeights write_patch_encoder_onnx(const std::string& path, const PatchEncoderSpec& s) {
  PatchEncoderWeights w = patch_encoder_weights(s);
  const int64_t S = s.image_size, p = s.patch, D = s.dim, P = s.tokens();
  onnx::ModelProto m;
  m.set_ir_version(7);
  m.set_producer_name("laof");
  m.set_doc_string("laof patch encoder: a fixed random projection of each " + std::to_string(p) +
                   "x" + std::to_string(p) + " patch (compute/features/patch_encoder.h)");
  onnx::OperatorSetIdProto* opset = m.add_opset_import();
  opset->set_domain("");
  opset->set_version(13);
  onnx::GraphProto* g = m.mutable_graph();
  g->set_name("laof_patch_encoder");
  value_info(g->add_input(), "image", {3, S, S});
  value_info(g->add_output(), "patch_features", {P, D});
  float_initializer(g, "W", {D, 3, p, p}, w.w);
  float_initializer(g, "B", {D}, w.b);
  onnx::TensorProto* shape = g->add_initializer();
  shape->set_name("tokens_shape");
  shape->set_data_type(onnx::TensorProto::INT64);
  shape->add_dims(3);
  for (int64_t v : {int64_t{-1}, D, P}) shape->add_int64_data(v);
  onnx::NodeProto* conv = g->add_node();
  conv->set_op_type("Conv");
  conv->set_name("patch_embed");
  for (const char* in : {"image", "W", "B"}) conv->add_input(in);
  conv->add_output("patch_map");
  ints_attribute(conv, "kernel_shape", {p, p});
  ints_attribute(conv, "strides", {p, p});
  ints_attribute(conv, "pads", {0, 0, 0, 0});
  onnx::NodeProto* reshape = g->add_node();
  reshape->set_op_type("Reshape");
  reshape->set_name("to_channels_by_tokens");
  reshape->add_input("patch_map");
  reshape->add_input("tokens_shape");
  reshape->add_output("channels_by_tokens");
  onnx::NodeProto* transpose = g->add_node();
  transpose->set_op_type("Transpose");
  transpose->set_name("to_tokens");
  transpose->add_input("channels_by_tokens");
  transpose->add_output("patch_features");
  ints_attribute(transpose, "perm", {0, 2, 1});
  std::string bytes;
  if (!m.SerializeToString(&bytes))
    throw std::runtime_error(path + ": could not serialise the ONNX model");
  io::write_file_atomic(path, bytes);
  return w;
}

std::vector<float> patch_encoder_reference(const PatchEncoderSpec& s, const PatchEncoderWeights& w,
                                           const uint8_t* frames, int n) {
  const int S = s.image_size, p = s.patch, D = s.dim, side = S / p, P = s.tokens();
  std::vector<float> out(static_cast<size_t>(n) * P * D);
  for (int f = 0; f < n; ++f)
    for (int i = 0; i < side; ++i)
      for (int j = 0; j < side; ++j)
        for (int d = 0; d < D; ++d) {
          double acc = w.b[static_cast<size_t>(d)];
          for (int c = 0; c < 3; ++c)
            for (int u = 0; u < p; ++u)
              for (int v = 0; v < p; ++v) {
                const uint8_t px =
                    frames[((static_cast<size_t>(f) * S + i * p + u) * S + j * p + v) * 3 + c];
                acc +=
                    static_cast<double>(w.w[((static_cast<size_t>(d) * 3 + c) * p + u) * p + v]) *
                    (px / 255.0 - 0.5);
              }
          out[(static_cast<size_t>(f) * P + i * side + j) * D + d] = static_cast<float>(acc);
        }
  return out;
}

}  // namespace laof::features
