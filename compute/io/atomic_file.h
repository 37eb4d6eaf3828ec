#pragma once
// The one way files are replaced in this project: a reader (or a rerun after a crash) sees the
// old file or the new one, whole, never a torn one, and after the call returns the new one
// survives a power loss. The rule, in this order:
//   1. write the content to a temporary file beside the target, named
//      <dir>/.<name>.tmp.<pid>.<counter> (hidden, and unique per process and call: two writers
//      never share one);
//   2. fsync the temporary file; 3. rename it over the target; 4. fsync the directory.
// On any failure the temporary file is removed, the target is left as it was, and
// std::runtime_error names the target and the step that failed (with strerror).
#include <string>
#include <string_view>

namespace laof::io {

// A fresh temporary name beside `target` (step 1's name), for writers that produce the file
// themselves (HDF5, OpenCV, a streaming encoder) before publish_file().
std::string temp_path_for(const std::string& target);

// Steps 2-4 for a temporary file that is already written and closed. Removes `tmp` on failure.
void publish_file(const std::string& tmp, const std::string& target);

// Steps 1-4 for content in memory.
void write_file_atomic(const std::string& target, std::string_view content);

}  // namespace laof::io
