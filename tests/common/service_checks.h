#pragma once
// Checks the service's multi-process tests share (tests/service/cluster, tests/security).
#include <string>
#include <vector>

namespace laof::testutil {

// SHA-256 of the final parameters of tests/service/jobs/FILE with OVERRIDES, trained by one
// in-process Trainer (2 threads): what every distributed run of it must reproduce bitwise.
std::string reference_sha(const std::string& file, const std::vector<std::string>& overrides);

// The first member named KEY, searched depth first in document order, of the first JSON
// object line of TEXT (a `laof ... --json` output): a string as it is, anything else as JSON
// text; "" when no line holds it.
std::string json_field(const std::string& text, const std::string& key);

}  // namespace laof::testutil
