#pragma once
// AdamW over one flat parameter buffer (decoupled weight decay, PyTorch's torch.optim.AdamW):
//   t <- t + 1
//   p <- p - lr * wd * p
//   m <- b1 m + (1 - b1) g;   v <- b2 v + (1 - b2) g^2
//   p <- p - lr * (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps)
// m and v are flat buffers with the parameters' layout (checkpointed with them).
#include <cstdint>
#include <vector>

namespace laof::nn {

struct AdamWConfig {
  float beta1 = 0.9f;
  float beta2 = 0.999f;
  float eps = 1e-8f;
  float weight_decay = 0.01f;
};

class AdamW {
 public:
  AdamW() = default;
  AdamW(int64_t size, AdamWConfig cfg);
  void step(float* params, const float* grads, float lr);
  int64_t steps() const { return t_; }
  const AdamWConfig& config() const { return cfg_; }
  std::vector<float>& m() { return m_; }
  std::vector<float>& v() { return v_; }
  const std::vector<float>& m() const { return m_; }
  const std::vector<float>& v() const { return v_; }
  void set_steps(int64_t t) { t_ = t; }

 private:
  AdamWConfig cfg_;
  std::vector<float> m_, v_;
  int64_t t_ = 0;
};

}  // namespace laof::nn
