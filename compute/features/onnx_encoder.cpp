#include "features/onnx_encoder.h"

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <set>
#include <stdexcept>

#include "io/files.h"
#include "io/sha256.h"
#include "onnx.pb.h"

namespace laof::features {

Normalise parse_normalise(const std::string& name) {
  if (name == "laof") return Normalise::kLaof;
  if (name == "imagenet") return Normalise::kImagenet;
  throw std::invalid_argument("normalisation '" + name + "' is unknown (laof, imagenet)");
}

const char* normalise_name(Normalise n) {
  return n == Normalise::kLaof ? "laof" : "imagenet";
}

namespace {
std::string shape_text(const std::vector<int64_t>& s) {
  std::string t = "[";
  for (size_t i = 0; i < s.size(); ++i)
    t += (i ? "," : "") + (s[i] < 0 ? std::string("N") : std::to_string(s[i]));
  return t + "]";
}

onnx::ModelProto parse_model(const std::string& path, const std::string& bytes) {
  onnx::ModelProto m;
  if (bytes.empty() || !m.ParseFromString(bytes) || !m.has_graph())
    throw std::runtime_error(path + ": not an ONNX model (the file does not parse as one)");
  return m;
}
}  // namespace

EncoderGraphInfo read_encoder_info(const std::string& path) {
  const onnx::ModelProto m = parse_model(path, io::read_file(path));
  std::set<std::string> initializers;
  for (const auto& t : m.graph().initializer()) initializers.insert(t.name());
  EncoderGraphInfo info;
  for (const auto& in : m.graph().input()) {
    if (initializers.count(in.name())) continue;
    info.input = in.name();
    if (!in.type().has_tensor_type())
      throw std::runtime_error(path + ": input '" + in.name() + "' is not a tensor");
    for (const auto& d : in.type().tensor_type().shape().dim())
      info.input_shape.push_back(d.has_dim_value() ? d.dim_value() : -1);
    break;
  }
  if (info.input.empty()) throw std::runtime_error(path + ": the graph has no input");
  for (const auto& out : m.graph().output()) info.outputs.push_back(out.name());
  if (info.outputs.empty()) throw std::runtime_error(path + ": the graph has no output");
  const std::vector<int64_t>& s = info.input_shape;
  if (s.size() != 4 || s[1] != 3 || s[2] < 1 || s[3] < 1 || s[2] != s[3])
    throw std::runtime_error(path + ": input '" + info.input + "' is " + shape_text(s) +
                             ", not an image [N,3,S,S] with a fixed size S");
  return info;
}

struct OnnxEncoder::Impl {
  std::string path, output, sha;
  EncoderGraphInfo info;
  Normalise normalise = Normalise::kLaof;
  int size = 0, tokens = 0, dim = 0;
  mutable cv::dnn::Net net;

  // [n, P, D] from the output blob.
  std::vector<float> to_tokens(const cv::Mat& out, int n) const {
    std::vector<float> f;
    if (out.dims == 3) {
      const int P = out.size[1], D = out.size[2];
      f.assign(out.ptr<float>(), out.ptr<float>() + static_cast<size_t>(n) * P * D);
    } else if (out.dims == 4) {
      const int D = out.size[1], P = out.size[2] * out.size[3];
      f.resize(static_cast<size_t>(n) * P * D);
      const float* src = out.ptr<float>();
      for (int i = 0; i < n; ++i)
        for (int d = 0; d < D; ++d)
          for (int p = 0; p < P; ++p)
            f[(static_cast<size_t>(i) * P + p) * D + d] =
                src[(static_cast<size_t>(i) * D + d) * P + p];
    } else if (out.dims == 2) {
      f.assign(out.ptr<float>(), out.ptr<float>() + static_cast<size_t>(n) * out.size[1]);
    } else {
      throw std::runtime_error(path + ": output '" + output + "' has rank " +
                               std::to_string(out.dims) +
                               " (expected [n,P,D], [n,D,h,w] or [n,D])");
    }
    return f;
  }

  cv::Mat run(const uint8_t* frames, int n) const {
    const int S = size;
    const int dims[4] = {n, 3, S, S};
    cv::Mat blob(4, dims, CV_32F);
    float* b = blob.ptr<float>();
    static const float mean[3] = {0.485f, 0.456f, 0.406f}, sd[3] = {0.229f, 0.224f, 0.225f};
    const size_t hw = static_cast<size_t>(S) * S;
    for (int i = 0; i < n; ++i)
      for (size_t p = 0; p < hw; ++p)
        for (int c = 0; c < 3; ++c) {
          const float x = frames[(static_cast<size_t>(i) * hw + p) * 3 + c] / 255.f;
          b[(static_cast<size_t>(i) * 3 + c) * hw + p] =
              normalise == Normalise::kLaof ? x - 0.5f : (x - mean[c]) / sd[c];
        }
    net.setInput(blob, info.input);
    return net.forward(output);
  }
};

OnnxEncoder::OnnxEncoder(const std::string& path, const std::string& output, Normalise normalise)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.path = path;
  m.normalise = normalise;
  const std::string bytes = io::read_file(path);
  m.sha = io::sha256_hex(bytes.data(), bytes.size());
  m.info = read_encoder_info(path);
  m.output = output.empty() ? m.info.outputs.front() : output;
  bool known = false;
  std::string names;
  for (const std::string& o : m.info.outputs) {
    known |= o == m.output;
    names += (names.empty() ? "" : ", ") + o;
  }
  if (!known)
    throw std::runtime_error(path + ": no output '" + m.output + "' (outputs: " + names + ")");
  m.size = static_cast<int>(m.info.input_shape[2]);
  try {
    m.net = cv::dnn::readNetFromONNX(std::vector<uchar>(bytes.begin(), bytes.end()));
    m.net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    m.net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path + ": OpenCV cannot load this model: " + e.what());
  }
  const std::vector<uint8_t> grey(static_cast<size_t>(m.size) * m.size * 3, 128);
  cv::Mat out;
  try {
    out = m.run(grey.data(), 1);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path + ": OpenCV cannot run this model on a [1,3," +
                             std::to_string(m.size) + "," + std::to_string(m.size) +
                             "] image: " + e.what());
  }
  const std::vector<float> f = m.to_tokens(out, 1);
  m.tokens = out.dims == 3 ? out.size[1] : out.dims == 4 ? out.size[2] * out.size[3] : 1;
  m.dim = out.dims == 4 ? out.size[1] : out.size[out.dims - 1];
  if (f.size() != static_cast<size_t>(m.tokens) * m.dim)
    throw std::runtime_error(path + ": output '" + m.output + "' has an unexpected size");
}

OnnxEncoder::~OnnxEncoder() = default;
int OnnxEncoder::image_size() const {
  return impl_->size;
}
int OnnxEncoder::tokens() const {
  return impl_->tokens;
}
int OnnxEncoder::dim() const {
  return impl_->dim;
}
const std::string& OnnxEncoder::output() const {
  return impl_->output;
}
const std::string& OnnxEncoder::path() const {
  return impl_->path;
}
const std::string& OnnxEncoder::sha256() const {
  return impl_->sha;
}

std::vector<float> OnnxEncoder::encode(const uint8_t* frames, int n, int height, int width,
                                       const std::string& where) const {
  const Impl& m = *impl_;
  if (height != m.size || width != m.size)
    throw std::runtime_error(m.path + ": input '" + m.info.input + "' takes " +
                             std::to_string(m.size) + "x" + std::to_string(m.size) + " images; " +
                             where + " has " + std::to_string(height) + "x" +
                             std::to_string(width) + " frames");
  if (n == 0) return {};
  cv::Mat out;
  try {
    out = m.run(frames, n);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(m.path + ": encoding " + where + " failed: " + e.what());
  }
  std::vector<float> f = m.to_tokens(out, n);
  if (f.size() != static_cast<size_t>(n) * m.tokens * m.dim)
    throw std::runtime_error(m.path + ": output '" + m.output + "' changed shape on " + where);
  return f;
}

}  // namespace laof::features
