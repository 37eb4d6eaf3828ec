#pragma once
// EMA vector quantiser (VQ-VAE with exponential-moving-average codebooks), LAPO-style.
//
// Input z [N, G*D*L] (G codebooks, D code dims, L latent slots; default 2*16*4 = 128).
// Element z[n, (g*D + d)*L + l] is component d of the vector v(n,g,l) in R^D. Each vector is
// replaced by its nearest code (squared Euclidean, first minimum on ties) of codebook g:
//   q(n,g,l) = E[g, argmin_m |v(n,g,l) - E[g,m]|^2]          E: buffer [G, M, D]
// Outputs
//   quantized = q with a straight-through gradient (d quantized / d z = identity);
//   loss      = commitment * mean((z - stopgrad(q))^2)       (gradient flows to z only);
//   perplexity = sum_g exp(-sum_m p_gm log(p_gm + 1e-10)), p_gm = share of vectors using code m.
// Training statistics (per shard, summed over shards): counts[g,m] = #vectors assigned to m,
// sums[g,m,:] = sum of those vectors. The stats hook then applies, with decay d and eps:
//   c <- d c + (1-d) counts;  n_g = sum_m c_gm;  c <- (c + eps) / (n_g + M eps) * n_g
//   w <- d w + (1-d) sums;    E <- w / c
// No gradient reaches the codebook. Init: E ~ U(-5/M, 5/M), w = E, c = 0.
//
// Dead-code restart (restart > 0; LBG-style splitting). After the EMA update, each code m of
// codebook g whose EMA count is below restart * n_g / M (used at under `restart` times the
// uniform share) is moved next to the code b with the largest count:
//   E[g,m] = E[g,b] + 0.1 * sd_g (.) xi,  xi ~ N(0, I) from CounterRng(0x7e57a127, {t, g, m})
// where sd_g is the per-dimension std of this step's vectors of codebook g (stats `sumsq`
// and `sums`) and t the number of updates so far (buffer `steps`); the two share b's count:
// c[g,b] = c[g,m] = c[g,b] / 2, w = E * c for both. Codes are visited in order m = 0..M-1, b
// re-chosen each time. A pure function of the reduced statistics, so it keeps the determinism
// contract. Off (restart = 0) the layout is the one above, so older checkpoints load.
#include <vector>

#include "nn/graph.h"

namespace laof::nn {

struct VqConfig {
  int num_codebooks = 2;
  int num_codes = 64;
  int code_dim = 16;
  int num_slots = 4;
  float decay = 0.999f;
  float eps = 1e-5f;
  float commitment = 0.05f;
  float restart = 0.f;  // dead-code restart threshold (share of the uniform usage), 0: off
  int latent_dim() const { return num_codebooks * code_dim * num_slots; }
};

struct VqOutput {
  Var quantized;             // [N, latent_dim]
  Var loss;                  // [1]
  std::vector<int> indices;  // [N, G, L] flattened: code index per vector
  float perplexity = 0.f;    // of this call's assignments
};

struct VectorQuantizerEMA {
  VqConfig cfg;
  BufferId embedding = -1, ema_count = -1, ema_weight = -1, steps = -1;
  StatId counts = -1, sums = -1, sumsq = -1;
  VectorQuantizerEMA() = default;
  VectorQuantizerEMA(ParamStore& s, const std::string& name, VqConfig config);
  VqOutput operator()(Graph& g, Var z) const;
  // Perplexity of summed counts (e.g. the reduced stats of all shards of a step).
  float perplexity_from_counts(const float* counts_gm) const;
  // The code index of every vector of z [n, latent_dim] (row-major) under the codebook held
  // in `buffers` (the model's buffer values): [n, G, L] flattened, as VqOutput::indices.
  std::vector<int> assign(const float* buffers, const float* z, int n,
                          const ParamStore& store) const;
};

}  // namespace laof::nn
