#include "methods/text_embedding.h"

#include <cctype>
#include <cmath>
#include <stdexcept>

#include "nn/rng.h"

namespace laof::methods {

std::vector<std::string> instruction_words(const std::string& text) {
  std::vector<std::string> words;
  std::string w;
  for (char c : text) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (u < 128 && std::isalnum(u)) {
      w.push_back(static_cast<char>(std::tolower(u)));
    } else if (!w.empty()) {
      words.push_back(w);
      w.clear();
    }
  }
  if (!w.empty()) words.push_back(w);
  return words;
}

std::vector<float> text_embedding(const std::string& text, int dim) {
  if (dim < 1) throw std::invalid_argument("text_embedding: dim must be >= 1");
  std::vector<double> acc(static_cast<size_t>(dim), 0.0);
  const std::vector<std::string> words = instruction_words(text);
  const double sd = 1.0 / std::sqrt(static_cast<double>(dim));
  for (const std::string& w : words) {
    uint64_t h = 1469598103934665603ULL;  // FNV-1a 64
    for (char c : w) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ULL;
    nn::CounterRng rng(h, {0x74657874ULL});  // "text"
    for (int d = 0; d < dim; ++d) acc[static_cast<size_t>(d)] += sd * rng.normal();
  }
  std::vector<float> e(static_cast<size_t>(dim), 0.f);
  if (!words.empty())
    for (int d = 0; d < dim; ++d)
      e[static_cast<size_t>(d)] = static_cast<float>(acc[static_cast<size_t>(d)] / words.size());
  return e;
}

nn::Tensor text_table(const std::vector<std::string>& vocabulary, int dim) {
  nn::Tensor t = nn::Tensor::zeros({static_cast<int>(vocabulary.size()), dim});
  for (size_t i = 0; i < vocabulary.size(); ++i) {
    const std::vector<float> e = text_embedding(vocabulary[i], dim);
    for (int d = 0; d < dim; ++d) t[static_cast<int64_t>(i) * dim + d] = e[static_cast<size_t>(d)];
  }
  return t;
}

nn::Tensor text_rows(const nn::Tensor& table, const std::vector<int>& ids) {
  const int V = table.dim(0), D = table.dim(1);
  nn::Tensor r = nn::Tensor::zeros({static_cast<int>(ids.size()), D});
  for (size_t i = 0; i < ids.size(); ++i)
    if (ids[i] >= 0 && ids[i] < V)
      for (int d = 0; d < D; ++d)
        r[static_cast<int64_t>(i) * D + d] = table[static_cast<int64_t>(ids[i]) * D + d];
  return r;
}

}  // namespace laof::methods
