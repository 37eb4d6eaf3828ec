#pragma once
// The service's topics and partitions (idl/laof_service.idl lists who writes what).
//   "<ns>"           job status, results, admission, the coordinator's logs (and submit and
//                    cancel from a client session without a client id)
//   "<ns>.from.<id>" worker <id>'s status and logs; client <id>'s submit and cancel
//   "<ns>.coord.<id>" worker <id>'s shard results (only the coordinator reads them; it reads
//                    "<ns>.coord" too)
//   "<ns>.w.<id>"    assignments and parameters for worker <id>; gradient slices for the
//                    ranges it owns (the sharded reduction, from any worker)
//   "<ns>.peer.<id>" the parameters of the ranges worker <id> owns (every worker reads
//                    "<ns>.peer.*")
// The partitions of one id let DDS Security scope an identity to its id (transport/origin.h).
// <ns> is the --partition option (default "laof"): several pools, or concurrent tests, can
// share a domain without seeing each other.
#include <string>
#include <vector>

#include "transport/dds.h"

namespace laof::service {

struct Topics {
  explicit Topics(const Participant& p);
  Entity submit, cancel, job_status, job_result, worker_status, admission, assign, params,
      shard_result, log, grad_range, param_range;
};

inline std::string coord_partition(const std::string& ns) {
  return ns + ".coord";
}
inline std::string worker_partition(const std::string& ns, const std::string& worker) {
  return ns + ".w." + worker;
}
inline std::string peer_partition(const std::string& ns, const std::string& worker) {
  return ns + ".peer." + worker;
}

// Options every program takes: --dds-config FILE, --domain N, --partition NS, and
// --public-status: the coordinator and workers also publish their status, results and log
// lines in DDS's default partition, where a tool that sets no partition (Cyclone's dynsub
// example) reads them. Commands and payloads stay in the pool's own partitions.
struct ServiceArgs {
  DomainConfig dds;
  std::string ns = "laof";
  bool public_status = false;
};
// transport/service_options.h declares them for CLI11 (add_service_options).

// The publisher of status topics and logs: partition <ns>, plus the default partition with
// --public-status.
Entity make_status_publisher(const Participant& p, const ServiceArgs& a);

}  // namespace laof::service
