#include "methods/codebook_use.h"

#include <algorithm>
#include <set>
#include <stdexcept>
#include <string>

namespace laof::methods {

CodebookUse codebook_use(const std::vector<int>& indices, int n, int G, int L, int M) {
  if (n < 0 || G < 1 || L < 1 || M < 1 ||
      indices.size() != static_cast<size_t>(n) * static_cast<size_t>(G) * static_cast<size_t>(L))
    throw std::invalid_argument("codebook_use: " + std::to_string(indices.size()) +
                                " indices for n*G*L = " + std::to_string(n) + "*" +
                                std::to_string(G) + "*" + std::to_string(L));
  for (int i : indices)
    if (i < 0 || i >= M)
      throw std::invalid_argument("codebook_use: code " + std::to_string(i) + " outside [0, " +
                                  std::to_string(M) + ")");
  const size_t row = static_cast<size_t>(G) * L;
  std::set<std::vector<int>> tuples;
  for (int b = 0; b < n; ++b)
    tuples.insert(std::vector<int>(indices.begin() + static_cast<std::ptrdiff_t>(b * row),
                                   indices.begin() + static_cast<std::ptrdiff_t>((b + 1) * row)));
  std::vector<std::vector<char>> used_slot(row, std::vector<char>(static_cast<size_t>(M), 0));
  std::vector<std::vector<char>> used_book(static_cast<size_t>(G),
                                           std::vector<char>(static_cast<size_t>(M), 0));
  for (int b = 0; b < n; ++b)
    for (int g = 0; g < G; ++g)
      for (int l = 0; l < L; ++l) {
        const int code = indices[static_cast<size_t>(b) * row + static_cast<size_t>(g) * L + l];
        used_slot[static_cast<size_t>(g) * L + l][static_cast<size_t>(code)] = 1;
        used_book[static_cast<size_t>(g)][static_cast<size_t>(code)] = 1;
      }
  CodebookUse u;
  u.distinct_latents = static_cast<int>(tuples.size());
  int total = 0;
  u.min_codes_per_slot = M;
  for (const auto& s : used_slot) {
    const int k = static_cast<int>(std::count(s.begin(), s.end(), 1));
    total += k;
    u.min_codes_per_slot = std::min(u.min_codes_per_slot, k);
  }
  u.codes_per_slot = static_cast<double>(total) / static_cast<double>(row);
  for (const auto& bk : used_book)
    u.dead_codes += static_cast<int>(std::count(bk.begin(), bk.end(), 0));
  if (n == 0) u.min_codes_per_slot = 0;
  return u;
}

}  // namespace laof::methods
