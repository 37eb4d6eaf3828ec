#pragma once
// Whole-file reads and directory creation, with errors that name the path. Atomic writes are
// io::write_file_atomic (io/atomic_file.h).
#include <string>

namespace laof::io {

std::string read_file(const std::string& path);  // the whole file; throws naming it
void make_dirs(const std::string& path);         // mkdir -p; throws naming it

}  // namespace laof::io
