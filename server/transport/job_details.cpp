#include "transport/job_details.h"

#include <google/protobuf/util/json_util.h>

#include <cmath>
#include <stdexcept>

namespace laof::service {

std::string details_json(const proto::JobDetails& d) {
  google::protobuf::util::JsonPrintOptions o;
  o.preserve_proto_field_names = true;
  std::string out;
  const auto st = google::protobuf::util::MessageToJsonString(d, &out, o);
  if (!st.ok()) throw std::runtime_error("job details as JSON: " + st.ToString());
  return out;
}

proto::JobDetails parse_details_json(const std::string& json) {
  proto::JobDetails d;
  const auto st = google::protobuf::util::JsonStringToMessage(json, &d);
  if (!st.ok()) throw std::runtime_error("job details JSON: " + st.ToString());
  return d;
}

double rounded(double v, int decimals) {
  if (!std::isfinite(v)) return 0.0;  // JSON has no NaN or infinity
  const double scale = std::pow(10.0, decimals);
  return std::round(v * scale) / scale;
}

void add_ids(google::protobuf::RepeatedPtrField<std::string>* field,
             const std::set<std::string>& ids) {
  for (const std::string& id : ids) field->Add(std::string(id));
}

}  // namespace laof::service
