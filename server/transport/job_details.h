#pragma once
// A finished job's details (proto JobDetails, proto/laof/job_details.proto) as the JSON text
// of JobResult.details_json and result.json, and back. Protobuf's JSON mapping with the proto
// field names: strings of any length and content (worker ids, paths with quotes or
// backslashes) are escaped, never truncated. Throws std::runtime_error naming the problem.
#include <set>
#include <string>

#include "laof/job_details.pb.h"

namespace laof::service {

std::string details_json(const proto::JobDetails& d);
proto::JobDetails parse_details_json(const std::string& json);

// `v` rounded to `decimals` decimals (the precision a figure is shown with).
double rounded(double v, int decimals);
// Appends the ids (sorted, as a std::set holds them) to a repeated string field.
void add_ids(google::protobuf::RepeatedPtrField<std::string>* field,
             const std::set<std::string>& ids);

}  // namespace laof::service
