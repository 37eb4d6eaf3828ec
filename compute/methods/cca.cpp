#include "methods/cca.h"

#include <Eigen/Dense>
#include <algorithm>
#include <stdexcept>
#include <string>

#include "nn/rng.h"

namespace laof::methods {
namespace {
using Mat = Eigen::MatrixXd;

Mat centred(const std::vector<float>& v, int n, int cols) {
  Mat m(n, cols);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < cols; ++j) m(i, j) = v[static_cast<size_t>(i) * cols + j];
  m.rowwise() -= m.colwise().mean();
  return m;
}

// Inverse square root of a symmetric positive (semi)definite matrix with a ridge.
Mat inv_sqrt(const Mat& c, double ridge) {
  const double scale = c.trace() / static_cast<double>(c.rows());
  Mat r = c + Mat::Identity(c.rows(), c.cols()) * (ridge * (scale > 0 ? scale : 1.0));
  Eigen::SelfAdjointEigenSolver<Mat> es(r);
  Eigen::VectorXd d = es.eigenvalues().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  return es.eigenvectors() * d.asDiagonal() * es.eigenvectors().transpose();
}
}  // namespace

double CcaResult::mean() const {
  if (correlations.empty()) return 0.0;
  double s = 0.0;
  for (double c : correlations) s += c;
  return s / static_cast<double>(correlations.size());
}

CcaResult cca(const std::vector<float>& x, int n, int p, const std::vector<float>& y, int q,
              int pca_dims, double ridge) {
  if (n < 3 || p < 1 || q < 1) throw std::invalid_argument("cca: need n >= 3 and non-empty X, Y");
  if (x.size() != static_cast<size_t>(n) * p || y.size() != static_cast<size_t>(n) * q)
    throw std::invalid_argument("cca: X or Y size does not match n=" + std::to_string(n));
  Mat X = centred(x, n, p);
  Mat Y = centred(y, n, q);
  // PCA of X.
  const int k = std::max(1, std::min({pca_dims, p, n - 1}));
  Eigen::SelfAdjointEigenSolver<Mat> es(X.transpose() * X / static_cast<double>(n - 1));
  Mat top = es.eigenvectors().rightCols(k);  // eigenvalues ascending: the last k are the top
  X = X * top;
  // Drop columns of Y that are (numerically) linear combinations of the others: a one-hot
  // encoding has rank q - 1 after centring.
  {
    Eigen::ColPivHouseholderQR<Mat> qr(Y);
    qr.setThreshold(1e-9);
    const int rank = static_cast<int>(qr.rank());
    if (rank < q) {
      Mat keep(n, rank);
      for (int j = 0; j < rank; ++j) keep.col(j) = Y.col(qr.colsPermutation().indices()(j));
      Y = keep;
    }
  }
  const double inv = 1.0 / static_cast<double>(n - 1);
  const Mat cxx = X.transpose() * X * inv, cyy = Y.transpose() * Y * inv,
            cxy = X.transpose() * Y * inv;
  const Mat t = inv_sqrt(cxx, ridge) * cxy * inv_sqrt(cyy, ridge);
  Eigen::JacobiSVD<Mat> svd(t);
  CcaResult r;
  for (int i = 0; i < svd.singularValues().size(); ++i)
    r.correlations.push_back(std::min(1.0, svd.singularValues()(i)));
  return r;
}

std::vector<float> one_hot(const std::vector<int>& labels, int num_classes) {
  std::vector<float> out(labels.size() * static_cast<size_t>(num_classes), 0.f);
  for (size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < 0 || labels[i] >= num_classes)
      throw std::invalid_argument("one_hot: label " + std::to_string(labels[i]) + " out of range");
    out[i * static_cast<size_t>(num_classes) + static_cast<size_t>(labels[i])] = 1.f;
  }
  return out;
}

std::vector<float> gaussian_noise(int n, int p, uint64_t seed) {
  nn::CounterRng rng(seed, {0xcca});
  std::vector<float> out(static_cast<size_t>(n) * p);
  for (auto& v : out) v = rng.normal();
  return out;
}

}  // namespace laof::methods
