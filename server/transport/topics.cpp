#include "transport/topics.h"

#include "laof_service.h"
#include "transport/wire.h"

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
      log(make_topic(p, &laof_wire_LogLine_desc, "laof_log", Profile::kLog)),
      grad_range(make_topic(p, &laof_wire_TensorChunk_desc, "laof_grad_range", Profile::kBulk)),
      // The latest chunk of every (job, range, chunk): a late joiner reads current parameters.
      param_range(make_topic(p, &laof_wire_RangeChunk_desc, "laof_param_range", Profile::kState)) {}

Entity make_status_publisher(const Participant& p, const ServiceArgs& a) {
  if (!a.public_status) return make_publisher(p, a.ns);
  Qos q;
  const char* names[2] = {a.ns.c_str(), ""};
  dds_qset_partition(q.get(), 2, names);
  return Entity(dds_create_publisher(p.get(), q.get(), nullptr),
                "dds_create_publisher(" + a.ns + " + default partition)");
}

}  // namespace laof::service
