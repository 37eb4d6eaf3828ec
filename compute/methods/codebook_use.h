#pragma once
// Codebook use over a fixed set of windows, in terms that cannot be mistaken for health:
//   indices [n, G, L]: the code of every (window, codebook g, slot l) (VqOutput::indices)
//   distinct_latents   number of distinct quantised latents (distinct G*L index tuples);
//                      1 means the FDM sees the same latent for every window (collapse)
//   codes_per_slot     mean over the G*L slots of the number of distinct codes used there
//   min_codes_per_slot the smallest of those
//   dead_codes         codes of any codebook used by no slot of any window (of G*M)
// (The per-step `vq_perp` pools the L slots of a codebook and sums over codebooks, so L slots
// each stuck on its own code read L*G, e.g. 8: it cannot tell a collapse from health.)
#include <vector>

namespace laof::methods {

struct CodebookUse {
  int distinct_latents = 0;
  double codes_per_slot = 0.0;
  int min_codes_per_slot = 0;
  int dead_codes = 0;
};

// Throws std::invalid_argument when indices.size() != n*G*L or an index is outside [0, M).
CodebookUse codebook_use(const std::vector<int>& indices, int n, int G, int L, int M);

}  // namespace laof::methods
