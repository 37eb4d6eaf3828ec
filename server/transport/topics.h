#pragma once
// The service's topics and partitions (idl/laof_service.idl lists who writes what).
//   "<ns>"           submit, cancel, job status, results, worker status and admission, logs
//   "<ns>.coord"     shard results (only the coordinator reads them)
//   "<ns>.w.<id>"    assignments and parameters for worker <id>
// <ns> is the --partition option (default "laof"): several pools, or concurrent tests, can
// share a domain without seeing each other.
#include <string>
#include <vector>

#include "transport/dds.h"

namespace laof::service {

struct Topics {
  explicit Topics(const Participant& p);
  Entity submit, cancel, job_status, job_result, worker_status, admission, assign, params,
      shard_result, log;
};

inline std::string coord_partition(const std::string& ns) {
  return ns + ".coord";
}
inline std::string worker_partition(const std::string& ns, const std::string& worker) {
  return ns + ".w." + worker;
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
