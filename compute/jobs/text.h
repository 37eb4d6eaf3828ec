#pragma once
// Small text helpers for the jobs' progress lines.
#include <string>

namespace laof::jobs {

// printf of one number with the format f (a literal of the caller's, e.g. "%.3f").
std::string fmt(const char* f, double v);

}  // namespace laof::jobs
