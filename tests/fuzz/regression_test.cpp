// Replays every checked-in fuzz input (corpus/<target>/*: the seeds and every input that
// once crashed a target) through the same target functions libFuzzer runs, with the normal
// compiler, so a regression fails ctest even where clang's libFuzzer is not available.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "fuzz_targets.h"

namespace laof::fuzz {

namespace {

namespace fs = std::filesystem;

std::vector<uint8_t> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class Corpus : public ::testing::TestWithParam<Target> {};

TEST_P(Corpus, EveryCheckedInInputIsHandled) {
  const fs::path dir = fs::path(LAOF_FUZZ_CORPUS) / GetParam().name;
  ASSERT_TRUE(fs::is_directory(dir)) << dir;
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::vector<uint8_t> bytes = read_bytes(e.path());
    SCOPED_TRACE(e.path().string());
    EXPECT_NO_THROW(GetParam().fn(bytes.data(), bytes.size()));
    ++n;
  }
  EXPECT_GT(n, 0) << "no inputs in " << dir;
}

INSTANTIATE_TEST_SUITE_P(Fuzz, Corpus, ::testing::ValuesIn(kTargets),
                         [](const auto& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace laof::fuzz
