#pragma once
// Canonical correlation analysis between representations and true actions (the paper's
// appendix table): X [n, p] is centred and reduced to its top k principal components
// (k = min(pca_dims, p, n - 1)); Y [n, q] is centred (for discrete actions pass a one-hot
// encoding: one column is dropped internally, the rest span the same space). The canonical
// correlations are the singular values of  Cxx^-1/2 Cxy Cyy^-1/2  (covariances with a ridge
// of `ridge` times the mean variance on the diagonal, for numerical safety), in [0, 1],
// sorted descending. A control with Gaussian noise in place of X (same n, k) measures the
// finite-sample bias.
#include <cstdint>
#include <vector>

namespace laof::methods {

struct CcaResult {
  std::vector<double> correlations;  // descending, min(k, q) values
  double first() const { return correlations.empty() ? 0.0 : correlations[0]; }
  double mean() const;
};

CcaResult cca(const std::vector<float>& x, int n, int p, const std::vector<float>& y, int q,
              int pca_dims = 50, double ridge = 1e-6);
std::vector<float> one_hot(const std::vector<int>& labels, int num_classes);
// Gaussian noise [n, p] from the counter RNG: the control representation.
std::vector<float> gaussian_noise(int n, int p, uint64_t seed);

}  // namespace laof::methods
