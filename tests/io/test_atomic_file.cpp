// io/atomic_file.h: the one replace-a-file rule. The target is either the old file or the new
// one, no temporary file is left behind, and failures name the target.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "common/temp_dir.h"
#include "io/atomic_file.h"

namespace laof::io {
namespace {
namespace fs = std::filesystem;

class AtomicFile : public ::testing::Test {
 protected:
  std::string at(const std::string& name) const { return tmp_.file(name); }
  std::string read(const std::string& name) const {
    std::ifstream f(dir_ / name, std::ios::binary);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
  }
  std::set<std::string> names() const {
    const std::vector<std::string> v = tmp_.listing();
    return {v.begin(), v.end()};
  }
  test::TempDir tmp_{"laof_atomic_"};
  const fs::path& dir_ = tmp_.path();
};

TEST_F(AtomicFile, WritesAndReplacesLeavingOnlyTheTarget) {
  write_file_atomic(at("x.txt"), "one");
  EXPECT_EQ(read("x.txt"), "one");
  const std::string big(1 << 20, 'b');
  write_file_atomic(at("x.txt"), big);
  EXPECT_EQ(read("x.txt"), big);
  write_file_atomic(at("x.txt"), "");
  EXPECT_EQ(read("x.txt"), "");
  EXPECT_EQ(names(), (std::set<std::string>{"x.txt"}));
}

TEST_F(AtomicFile, TemporaryNamesAreHiddenBesideTheTargetAndNeverRepeat) {
  const std::string a = temp_path_for(at("y.bin")), b = temp_path_for(at("y.bin"));
  EXPECT_NE(a, b);
  EXPECT_EQ(fs::path(a).parent_path(), dir_);
  EXPECT_EQ(fs::path(a).filename().string().rfind(".y.bin.tmp." + std::to_string(::getpid()), 0),
            0u)
      << a;
}

TEST_F(AtomicFile, AFailureNamesTheTargetKeepsTheOldFileAndLeavesNoTemporary) {
  write_file_atomic(at("keep.txt"), "old");
  // The target is a non-empty directory: the rename fails after the temporary was written.
  fs::create_directories(dir_ / "busy" / "inside");
  try {
    write_file_atomic(at("busy"), "new");
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(at("busy") + ": cannot rename"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(names(), (std::set<std::string>{"keep.txt", "busy"}));
  EXPECT_EQ(read("keep.txt"), "old");
  // A missing directory: the temporary cannot be created.
  try {
    write_file_atomic(at("no/such/dir/f.txt"), "x");
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("f.txt: cannot create the temporary file"),
              std::string::npos)
        << e.what();
  }
  // publish_file of a temporary that does not exist names both.
  try {
    publish_file(at(".gone.tmp"), at("keep.txt"));
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("keep.txt: cannot fsync the temporary file"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(read("keep.txt"), "old");
}

TEST_F(AtomicFile, PublishMovesAFileWrittenByAnotherLibrary) {
  const std::string tmp = temp_path_for(at("z.dat"));
  std::ofstream(tmp, std::ios::binary) << "made elsewhere";
  publish_file(tmp, at("z.dat"));
  EXPECT_EQ(read("z.dat"), "made elsewhere");
  EXPECT_EQ(names(), (std::set<std::string>{"z.dat"}));
}

}  // namespace
}  // namespace laof::io
