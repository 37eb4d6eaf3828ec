#include "service/topics.h"

#include <cstdlib>

#include "laof_service.h"
#include "service/wire.h"

namespace laof::service {

Topics::Topics(const Participant& p)
    : submit(make_topic(p, &laof_wire_Submit_desc, "laof_submit", Profile::kCommand)),
      cancel(make_topic(p, &laof_wire_Cancel_desc, "laof_cancel", Profile::kCommand)),
      job_status(make_topic(p, &laof_wire_JobStatus_desc, "laof_job_status", Profile::kState)),
      job_result(make_topic(p, &laof_wire_JobResult_desc, "laof_job_result", Profile::kState)),
      worker_status(
          make_topic(p, &laof_wire_WorkerStatus_desc, "laof_worker_status", Profile::kState)),
      admission(
          make_topic(p, &laof_wire_WorkerAdmission_desc, "laof_worker_admission", Profile::kState)),
      assign(make_topic(p, &laof_wire_Assign_desc, "laof_assign", Profile::kCommand)),
      params(make_topic(p, &laof_wire_TensorChunk_desc, "laof_params", Profile::kBulk)),
      shard_result(make_topic(p, &laof_wire_TensorChunk_desc, "laof_shard_result", Profile::kBulk)),
      log(make_topic(p, &laof_wire_LogLine_desc, "laof_log", Profile::kLog)) {}

ServiceArgs take_service_args(std::vector<std::string>& args) {
  ServiceArgs s;
  s.dds = take_domain_args(args);
  if (const char* env = std::getenv("LAOF_PARTITION"); env != nullptr && *env != 0) s.ns = env;
  if (const char* env = std::getenv("LAOF_PUBLIC_STATUS"); env != nullptr)
    s.public_status = std::string(env) == "1";
  std::vector<std::string> rest;
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--public-status") {
      s.public_status = true;
    } else if (args[i] == "--partition") {
      if (i + 1 >= args.size()) throw std::invalid_argument("--partition needs a value");
      s.ns = args[++i];
    } else {
      rest.push_back(args[i]);
    }
  }
  if (auto e = check_id(s.ns, "partition"); !e.empty()) throw std::invalid_argument(e);
  args = rest;
  return s;
}

Entity make_status_publisher(const Participant& p, const ServiceArgs& a) {
  if (!a.public_status) return make_publisher(p, a.ns);
  Qos q;
  const char* names[2] = {a.ns.c_str(), ""};
  dds_qset_partition(q.get(), 2, names);
  return Entity(dds_create_publisher(p.get(), q.get(), nullptr),
                "dds_create_publisher(" + a.ns + " + default partition)");
}

}  // namespace laof::service
