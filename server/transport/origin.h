#pragma once
// Which participant sent a sample, as far as its writer's partition tells (issue 14: ids bound
// to identities). Each worker publishes its status and log lines only in "<ns>.from.<id>" and
// its shard results only in "<ns>.coord.<id>"; a client with an id publishes its submissions
// and cancels only in "<ns>.from.<client>". With per-id DDS Security identities
// (deploy/security/make-pki.sh --workers / --clients) an identity's grant allows it only its
// own partitions, so the partition names the identity; without them it is a claim, as the id
// in the sample is.
//
// The coordinator reads "<ns>" and "<ns>.from.*" (shard results: "<ns>.coord" and
// "<ns>.coord.*"). For each sample it looks up the writer (the sample's publication handle,
// dds_get_matched_publication_data) and takes the id after "<ns>.from." / "<ns>.coord." in its
// partitions: a sample whose claimed id differs is refused, as is a writer naming two ids (an
// access control that allows a writer when any one of its partitions is granted would let an
// identity add another's). A writer without such a partition (a role-based identity, or
// none) is accepted unless `bind` (laof-coordinator --bind-ids) is set.
#include <dds/dds.h>

#include <map>
#include <string>
#include <vector>

#include "transport/dds.h"

namespace laof::service {

inline std::string from_partition(const std::string& ns, const std::string& id) {
  return ns + ".from." + id;
}
inline std::string coord_partition(const std::string& ns, const std::string& id) {
  return ns + ".coord." + id;
}
// The characters an id may have to name a partition of its own (no DDS wildcards).
bool partition_safe_id(const std::string& id);

class Origins {
 public:
  Origins(std::string ns, bool bind) : ns_(std::move(ns)), bind_(bind) {}
  // "" when the sample that `reader` took (its info) may be taken as sent by `id`; else why
  // not. `coord`: a shard result (its writer's partition is "<ns>.coord.<id>"), else a status,
  // log line, submission or cancel ("<ns>.from.<id>"). A state change of an instance (no valid
  // data) whose writer is gone already is accepted: only its writer can have sent it.
  std::string refusal(dds_entity_t reader, const dds_sample_info_t& info, bool coord,
                      const std::string& id);

 private:
  struct Writer {
    bool known = false;                    // it was matched when first looked up
    std::vector<std::string> from, coord;  // the ids its partitions name
  };
  const Writer& writer(dds_entity_t reader, dds_instance_handle_t handle);
  std::string ns_;
  bool bind_;
  std::map<dds_instance_handle_t, Writer> writers_;
};

}  // namespace laof::service
