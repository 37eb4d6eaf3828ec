// dataset_files on a manifest that lists one file in both splits (a file split by trajectory,
// `laof dataset split`): the flow job must see it once, or it would process it twice.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "data/dataset.h"
#include "flow/job.h"

namespace laof::flow {
namespace {

namespace fs = std::filesystem;

TEST(DatasetFiles, AFileInBothSplitsIsListedOnce) {
  const fs::path dir =
      fs::temp_directory_path() / ("laof_flow_files_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  data::Manifest m;
  m.env = "bigfish";
  m.files.push_back({"a.hdf5", "train", {{0, "demo1", 5, 0, 0}, {0, "demo3", 5, 0, 0}}});
  m.files.push_back({"a.hdf5", "test", {{1, "demo2", 5, 0, 0}}});
  m.files.push_back({"b.hdf5", "train", {{2, "demo1", 5, 0, 0}}});
  data::write_manifest(dir.string(), m);
  EXPECT_EQ(dataset_files(dir.string()),
            (std::vector<std::string>{(dir / "a.hdf5").string(), (dir / "b.hdf5").string()}));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace laof::flow
