#pragma once
// A frozen text encoder for task instructions (issue 18: the paper conditions its LIBERO
// models on a frozen T5 embedding of the instruction; `reach` is our stand-in). No model file:
// a bag of words with fixed random word vectors,
//   words(s)   the maximal runs of ASCII letters and digits of s, lower-cased
//   v(w)       D values drawn N(0, 1/D) from CounterRng(FNV-1a 64 of w, {"text"}): the same
//              vector for the same word in every process and dataset
//   e(s)       the mean of v(w) over words(s) (0 for a text without words)        [D]
// so instructions that share words get correlated embeddings, word order does not matter, and
// an instruction never seen in training still has one. Nothing is trained.
#include <string>
#include <vector>

#include "nn/tensor.h"

namespace laof::methods {

std::vector<std::string> instruction_words(const std::string& text);
std::vector<float> text_embedding(const std::string& text, int dim);
// Rows e(vocabulary[i]): [V, D].
nn::Tensor text_table(const std::vector<std::string>& vocabulary, int dim);
// Rows of `table` [V, D] for ids [B] (-1 or out of range: zeros): [B, D].
nn::Tensor text_rows(const nn::Tensor& table, const std::vector<int>& ids);

}  // namespace laof::methods
