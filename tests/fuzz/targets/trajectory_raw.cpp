// HDF5 trajectory files byte for byte: the bytes become a file that TrajectoryFileReader opens,
// inspects and reads completely (every group, every field, and a few frames through
// read_frames). This mostly fuzzes libhdf5's own parser, which crashes on some corrupt files
// (README "Security and hardening"); not part of the CI run.
#include <unistd.h>

#include <fstream>
#include <stdexcept>

#include "data/trajectory_file.h"
#include "fuzz_targets.h"

namespace laof::fuzz {

std::string scratch_path(const char* what);  // checkpoint.cpp

int read_trajectory_file(const std::string& path) {
  try {
    data::TrajectoryFileReader r(path);
    const data::FileInfo info = r.inspect_all();
    int read = 0;
    for (const data::GroupInfo& g : info.groups) {
      if (++read > 4) break;
      const data::Trajectory t = r.read(g.name, data::kAllFields);
      if (t.T != g.T || t.H != g.H || t.W != g.W ||
          t.obs.size() != static_cast<size_t>(t.T) * t.frame_bytes())
        throw std::logic_error("read() disagrees with inspect() or its own shape");
      const int64_t n = t.T < 2 ? t.T : 2;
      std::vector<uint8_t> frames(static_cast<size_t>(n) * t.frame_bytes());
      r.read_frames(g.name, "obs", 0, n, frames.data());
      if (!std::equal(frames.begin(), frames.end(), t.obs.begin()))
        throw std::logic_error("read_frames disagrees with read()");
    }
  } catch (const std::runtime_error&) {
  }
  return 0;
}

int trajectory_raw(const uint8_t* data, size_t size) {
  const std::string path = scratch_path("traj.h5");
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  read_trajectory_file(path);
  std::remove(path.c_str());
  return 0;
}

}  // namespace laof::fuzz
