#include "jobs/text.h"

#include <cstdio>

namespace laof::jobs {

std::string fmt(const char* f, double v) {
  char b[64];
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wformat-nonliteral"
  std::snprintf(b, sizeof b, f, v);  // f: a literal of the caller's
#pragma GCC diagnostic pop
  return b;
}

}  // namespace laof::jobs
