#include "nn/latent/vq_ema.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "nn/rng.h"

namespace laof::nn {
namespace {
// Nearest code (squared Euclidean, first minimum on ties) of v [D] in codebook E_g [M, D].
int nearest(const float* v, const float* Eg, int M, int D) {
  int best = 0;
  float best_d = 0.f;
  for (int m = 0; m < M; ++m) {
    const float* e = Eg + static_cast<int64_t>(m) * D;
    float dist = 0.f;
    for (int d = 0; d < D; ++d) {
      const float t = v[d] - e[d];
      dist += t * t;
    }
    if (m == 0 || dist < best_d) {
      best_d = dist;
      best = m;
    }
  }
  return best;
}
}  // namespace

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
  if (cfg.restart < 0.f || cfg.restart >= 1.f)
    throw std::invalid_argument("VectorQuantizerEMA '" + name + "': restart must be in [0, 1)");
  if (cfg.restart > 0.f) {
    steps = s.add_buffer(name + ".steps", {1}, Init::zeros());
    sumsq = s.add_stat(name + ".sumsq", {G, D});
  }
  const int64_t e_off = s.buffers.slot(embedding).offset;
  const int64_t c_off = s.buffers.slot(ema_count).offset;
  const int64_t w_off = s.buffers.slot(ema_weight).offset;
  const int64_t t_off = steps >= 0 ? s.buffers.slot(steps).offset : -1;
  const int64_t sc = s.stats.slot(counts).offset, ss = s.stats.slot(sums).offset;
  const int64_t sq = sumsq >= 0 ? s.stats.slot(sumsq).offset : -1;
  const VqConfig c = cfg;
  s.add_stats_hook([=](const float* st, int /*n_shards*/, float* buf) {
    const int G2 = c.num_codebooks, M2 = c.num_codes, D2 = c.code_dim;
    const uint64_t t = t_off >= 0 ? static_cast<uint64_t>(buf[t_off]) : 0;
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
      if (c.restart <= 0.f) continue;
      // Dead-code restart: split the busiest code (see the header).
      double n_step = 0.0;
      for (int m = 0; m < M2; ++m) n_step += st[sc + gi * M2 + m];
      std::vector<float> sd(static_cast<size_t>(D2), 0.f);
      if (n_step > 0.0)
        for (int d = 0; d < D2; ++d) {
          double mean = 0.0;
          for (int m = 0; m < M2; ++m)
            mean += st[ss + (static_cast<int64_t>(gi) * M2 + m) * D2 + d];
          mean /= n_step;
          const double var = st[sq + static_cast<int64_t>(gi) * D2 + d] / n_step - mean * mean;
          sd[static_cast<size_t>(d)] = static_cast<float>(std::sqrt(std::max(0.0, var)));
        }
      const float dead = c.restart * nf / static_cast<float>(M2);
      for (int m = 0; m < M2; ++m) {
        if (cnt[m] >= dead) continue;
        int b = 0;
        for (int k = 1; k < M2; ++k)
          if (cnt[k] > cnt[b]) b = k;
        if (b == m) continue;
        cnt[b] *= 0.5f;
        cnt[m] = cnt[b];
        CounterRng rng(0x7e57a127ULL, {t, static_cast<uint64_t>(gi), static_cast<uint64_t>(m)});
        const int64_t rb = (static_cast<int64_t>(gi) * M2 + b) * D2;
        const int64_t rm = (static_cast<int64_t>(gi) * M2 + m) * D2;
        for (int d = 0; d < D2; ++d) {
          buf[e_off + rm + d] =
              buf[e_off + rb + d] + 0.1f * sd[static_cast<size_t>(d)] * rng.normal();
          buf[w_off + rm + d] = buf[e_off + rm + d] * cnt[m];
          buf[w_off + rb + d] = buf[e_off + rb + d] * cnt[b];
        }
      }
    }
    if (t_off >= 0) buf[t_off] += 1.f;
  });
}

std::vector<int> VectorQuantizerEMA::assign(const float* buffers, const float* z, int n,
                                            const ParamStore& store) const {
  const int G = cfg.num_codebooks, M = cfg.num_codes, D = cfg.code_dim, L = cfg.num_slots;
  const float* E = buffers + store.buffers.slot(embedding).offset;
  std::vector<int> out(static_cast<size_t>(n) * G * L);
  std::vector<float> v(static_cast<size_t>(D));
  const int row = cfg.latent_dim();
  for (int b = 0; b < n; ++b)
    for (int gi = 0; gi < G; ++gi)
      for (int l = 0; l < L; ++l) {
        const float* zr = z + static_cast<int64_t>(b) * row;
        for (int d = 0; d < D; ++d) v[static_cast<size_t>(d)] = zr[(gi * D + d) * L + l];
        out[(static_cast<size_t>(b) * G + gi) * L + l] =
            nearest(v.data(), E + static_cast<int64_t>(gi) * M * D, M, D);
      }
  return out;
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
  float* st_sumsq = g.training() && sumsq >= 0 ? g.stat(sumsq) : nullptr;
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
        const int best = nearest(v.data(), E + static_cast<int64_t>(gi) * M * D, M, D);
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
        if (st_sumsq)
          for (int d = 0; d < D; ++d)
            st_sumsq[gi * D + d] += v[static_cast<size_t>(d)] * v[static_cast<size_t>(d)];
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
