#include "transport/dds.h"

#include <fstream>
#include <sstream>
#include <thread>

namespace laof::service {

DdsError::DdsError(const std::string& what, dds_return_t rc)
    : std::runtime_error(what + ": " + dds_strretcode(rc)), rc_(rc) {}

dds_return_t check(dds_return_t rc, const std::string& what) {
  if (rc < 0) throw DdsError(what, rc);
  return rc;
}

void apply_profile(Qos& q, Profile p) {
  dds_qos_t* qos = q.get();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
  switch (p) {
    case Profile::kCommand:
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, 0);
      break;
    case Profile::kState:
      dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
      break;
    case Profile::kBulk:
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, 0);
      break;
    case Profile::kLog:
      dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 512);
      // Cyclone keeps transient-local history as deep as the durability-service history.
      dds_qset_durability_service(qos, 0, DDS_HISTORY_KEEP_LAST, 512, DDS_LENGTH_UNLIMITED,
                                  DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
      break;
  }
}

Participant::Participant(const DomainConfig& cfg) : domain_id_(cfg.domain) {
  const auto id = static_cast<dds_domainid_t>(cfg.domain);
  if (!cfg.config_file.empty()) {
    std::ifstream in(cfg.config_file);
    if (!in) throw std::runtime_error("cannot read DDS config '" + cfg.config_file + "'");
    std::stringstream ss;
    ss << in.rdbuf();
    const dds_entity_t d = dds_create_domain(id, ss.str().c_str());
    // A second participant of this process on the same domain shares the domain (and the
    // configuration it was created with).
    if (d != DDS_RETCODE_PRECONDITION_NOT_MET)
      domain_ = Entity(
          d, "dds_create_domain(" + std::to_string(cfg.domain) + ", " + cfg.config_file + ")");
  }
  participant_ = Entity(dds_create_participant(id, nullptr, nullptr),
                        "dds_create_participant(domain " + std::to_string(cfg.domain) + ")");
}

Entity make_topic(const Participant& p, const dds_topic_descriptor_t* desc, const char* name,
                  Profile profile) {
  Qos q;
  apply_profile(q, profile);
  return Entity(dds_create_topic(p.get(), desc, name, q.get(), nullptr),
                std::string("dds_create_topic(") + name + ")");
}

namespace {
// Sets the partitions and returns them as one text for error messages ("a, b").
std::string set_partitions(Qos& q, const std::vector<std::string>& partitions) {
  std::vector<const char*> names;
  std::string text;
  for (const auto& p : partitions) {
    names.push_back(p.c_str());
    text += (text.empty() ? "" : ", ") + p;
  }
  dds_qset_partition(q.get(), static_cast<uint32_t>(names.size()), names.data());
  return text;
}
}  // namespace

Entity make_publisher(const Participant& p, const std::vector<std::string>& partitions) {
  Qos q;
  const std::string names = set_partitions(q, partitions);
  return Entity(dds_create_publisher(p.get(), q.get(), nullptr),
                "dds_create_publisher(" + names + ")");
}

Entity make_subscriber(const Participant& p, const std::vector<std::string>& partitions) {
  Qos q;
  const std::string names = set_partitions(q, partitions);
  return Entity(dds_create_subscriber(p.get(), q.get(), nullptr),
                "dds_create_subscriber(" + names + ")");
}

Entity make_publisher(const Participant& p, const std::string& partition) {
  return make_publisher(p, std::vector<std::string>{partition});
}

Entity make_subscriber(const Participant& p, const std::string& partition) {
  return make_subscriber(p, std::vector<std::string>{partition});
}

Entity make_writer(dds_entity_t publisher, const Entity& topic, Profile profile) {
  Qos q;
  apply_profile(q, profile);
  if (profile == Profile::kState || profile == Profile::kLog)
    dds_qset_writer_data_lifecycle(q.get(), true);
  return Entity(dds_create_writer(publisher, topic.get(), q.get(), nullptr), "dds_create_writer");
}

Entity make_reader(dds_entity_t subscriber, const Entity& topic, Profile profile) {
  Qos q;
  apply_profile(q, profile);
  return Entity(dds_create_reader(subscriber, topic.get(), q.get(), nullptr), "dds_create_reader");
}

void write(const Entity& writer, const void* sample, const std::string& what) {
  check(dds_write(writer.get(), sample), "dds_write(" + what + ")");
}

int wait_matched(const Entity& writer, int n, std::chrono::milliseconds deadline) {
  const auto end = std::chrono::steady_clock::now() + deadline;
  for (;;) {
    dds_publication_matched_status_t st;
    check(dds_get_publication_matched_status(writer.get(), &st), "publication_matched_status");
    if (static_cast<int>(st.current_count) >= n || std::chrono::steady_clock::now() >= end)
      return static_cast<int>(st.current_count);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

Waitset::Waitset(const Participant& p)
    : ws_(dds_create_waitset(p.get()), "dds_create_waitset"),
      guard_(dds_create_guardcondition(p.get()), "dds_create_guardcondition") {
  check(dds_waitset_attach(ws_.get(), guard_.get(), guard_.get()), "dds_waitset_attach(guard)");
}

void Waitset::attach_reader(dds_entity_t reader) {
  Entity rc(dds_create_readcondition(reader, DDS_ANY_STATE), "dds_create_readcondition");
  check(dds_waitset_attach(ws_.get(), rc.get(), reader), "dds_waitset_attach(reader)");
  conditions_.push_back(std::move(rc));
}

void Waitset::wake() {
  dds_set_guardcondition(guard_.get(), true);
}

int Waitset::wait(std::chrono::milliseconds timeout) {
  dds_attach_t xs[16];
  const dds_return_t n =
      check(dds_waitset_wait(ws_.get(), xs, 16, DDS_MSECS(timeout.count())), "dds_waitset_wait");
  bool fired = false;
  check(dds_take_guardcondition(guard_.get(), &fired), "dds_take_guardcondition");
  return static_cast<int>(n);
}

}  // namespace laof::service
