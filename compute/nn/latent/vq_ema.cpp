#include "nn/latent/vq_ema.h"

#include <cmath>
#include <stdexcept>

namespace laof::nn {

VectorQuantizerEMA::VectorQuantizerEMA(ParamStore& s, const std::string& name, VqConfig config)
    : cfg(config) {
  const int G = cfg.num_codebooks, M = cfg.num_codes, D = cfg.code_dim;
  if (G <= 0 || M <= 0 || D <= 0 || cfg.num_slots <= 0)
    throw std::invalid_argument("VectorQuantizerEMA '" + name + "': sizes must be positive");
  embedding = s.add_buffer(name + ".embedding", {G, M, D}, Init::uniform(5.f / M));
  ema_count = s.add_buffer(name + ".ema_count", {G, M}, Init::zeros());
  ema_weight = s.add_buffer(name + ".ema_weight", {G, M, D}, Init::copy_of(embedding));
  counts = s.add_stat(name + ".counts", {G, M});
  sums = s.add_stat(name + ".sums", {G, M, D});
  const int64_t e_off = s.buffers.slot(embedding).offset;
  const int64_t c_off = s.buffers.slot(ema_count).offset;
  const int64_t w_off = s.buffers.slot(ema_weight).offset;
  const int64_t sc = s.stats.slot(counts).offset, ss = s.stats.slot(sums).offset;
  const VqConfig c = cfg;
  s.add_stats_hook([=](const float* st, int /*n_shards*/, float* buf) {
    const int G2 = c.num_codebooks, M2 = c.num_codes, D2 = c.code_dim;
    for (int gi = 0; gi < G2; ++gi) {
      float* cnt = buf + c_off + static_cast<int64_t>(gi) * M2;
      double n = 0.0;
      for (int m = 0; m < M2; ++m) {
        cnt[m] = c.decay * cnt[m] + (1.f - c.decay) * st[sc + gi * M2 + m];
        n += cnt[m];
      }
      if (n <= 0.0) continue;  // no vector was assigned anywhere this step
      const float nf = static_cast<float>(n);
      for (int m = 0; m < M2; ++m) cnt[m] = (cnt[m] + c.eps) / (nf + M2 * c.eps) * nf;
      for (int m = 0; m < M2; ++m) {
        const int64_t row = (static_cast<int64_t>(gi) * M2 + m) * D2;
        for (int d = 0; d < D2; ++d) {
          float& w = buf[w_off + row + d];
          w = c.decay * w + (1.f - c.decay) * st[ss + row + d];
          buf[e_off + row + d] = w / cnt[m];
        }
      }
    }
  });
}

VqOutput VectorQuantizerEMA::operator()(Graph& g, Var z) const {
  const Tensor& zv = g.value(z);
  const int G = cfg.num_codebooks, M = cfg.num_codes, D = cfg.code_dim, L = cfg.num_slots;
  if (zv.rank() != 2 || zv.dim(1) != cfg.latent_dim())
    throw std::invalid_argument("VectorQuantizerEMA: z must be [N," +
                                std::to_string(cfg.latent_dim()) + "], got " +
                                to_string(zv.shape()));
  const int n = zv.dim(0);
  const float* E = g.buffer(embedding);
  float* st_counts = g.training() ? g.stat(counts) : nullptr;
  float* st_sums = g.training() ? g.stat(sums) : nullptr;
  Tensor q = Tensor::empty(zv.shape());
  VqOutput out;
  out.indices.resize(static_cast<size_t>(n) * G * L);
  std::vector<float> usage(static_cast<size_t>(G) * M, 0.f);
  std::vector<float> v(static_cast<size_t>(D));
  double sq = 0.0;
  const int row = cfg.latent_dim();
  for (int b = 0; b < n; ++b)
    for (int gi = 0; gi < G; ++gi)
      for (int l = 0; l < L; ++l) {
        const float* zr = zv.data() + static_cast<int64_t>(b) * row;
        for (int d = 0; d < D; ++d) v[static_cast<size_t>(d)] = zr[(gi * D + d) * L + l];
        int best = 0;
        float best_d = 0.f;
        for (int m = 0; m < M; ++m) {
          const float* e = E + (static_cast<int64_t>(gi) * M + m) * D;
          float dist = 0.f;
          for (int d = 0; d < D; ++d) {
            const float t = v[static_cast<size_t>(d)] - e[d];
            dist += t * t;
          }
          if (m == 0 || dist < best_d) {
            best_d = dist;
            best = m;
          }
        }
        out.indices[(static_cast<size_t>(b) * G + gi) * L + l] = best;
        usage[static_cast<size_t>(gi * M + best)] += 1.f;
        const float* e = E + (static_cast<int64_t>(gi) * M + best) * D;
        float* qr = q.data() + static_cast<int64_t>(b) * row;
        for (int d = 0; d < D; ++d) {
          qr[(gi * D + d) * L + l] = e[d];
          const float t = v[static_cast<size_t>(d)] - e[d];
          sq += static_cast<double>(t) * t;
        }
        if (st_counts) {
          st_counts[gi * M + best] += 1.f;
          float* srow = st_sums + (static_cast<int64_t>(gi) * M + best) * D;
          for (int d = 0; d < D; ++d) srow[d] += v[static_cast<size_t>(d)];
        }
      }
  out.perplexity = perplexity_from_counts(usage.data());
  const bool rg = g.requires_grad(z);
  // Straight-through: forward value q, backward identity to z.
  out.quantized = g.record(q, rg, [z](Graph& gr, Var self) {
    const float* dy = gr.grad(self).data();
    float* dz = gr.grad(z).data();
    for (int64_t i = 0, k = gr.value(self).size(); i < k; ++i) dz[i] += dy[i];
  });
  const int64_t numel_z = zv.size();
  const float commit = cfg.commitment;
  const float loss_value =
      numel_z > 0 ? commit * static_cast<float>(sq / static_cast<double>(numel_z)) : 0.f;
  out.loss =
      g.record(Tensor::full({1}, loss_value), rg, [z, q, commit, numel_z](Graph& gr, Var self) {
        const float k = commit * 2.f / static_cast<float>(numel_z) * gr.grad(self)[0];
        const float* zp = gr.value(z).data();
        float* dz = gr.grad(z).data();
        for (int64_t i = 0; i < numel_z; ++i) dz[i] += k * (zp[i] - q[i]);
      });
  return out;
}

float VectorQuantizerEMA::perplexity_from_counts(const float* counts_gm) const {
  const int G = cfg.num_codebooks, M = cfg.num_codes;
  float total = 0.f;
  for (int gi = 0; gi < G; ++gi) {
    double n = 0.0;
    for (int m = 0; m < M; ++m) n += counts_gm[gi * M + m];
    if (n <= 0.0) continue;
    double h = 0.0;
    for (int m = 0; m < M; ++m) {
      const double p = counts_gm[gi * M + m] / n;
      h -= p * std::log(p + 1e-10);
    }
    total += static_cast<float>(std::exp(h));
  }
  return total;
}

}  // namespace laof::nn
