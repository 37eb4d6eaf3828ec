#pragma once
// Thin C++ layer over Cyclone DDS's C API (0.10): one owner type per handle, one function that
// turns a negative dds_return_t into an exception, QoS profiles as named functions, and a
// waitset whose every wait has a deadline.
//
// Threading: no listeners. Each program's main loop waits on a Waitset (read conditions and a
// guard condition); SIGTERM/SIGINT wake it through the guard (see signals.h).
#include <dds/dds.h>

#include <chrono>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace laof::service {

class DdsError : public std::runtime_error {
 public:
  DdsError(const std::string& what, dds_return_t rc);
  dds_return_t code() const { return rc_; }

 private:
  dds_return_t rc_;
};

// Returns rc if rc >= 0, else throws DdsError("<what>: <dds_strretcode(rc)>").
dds_return_t check(dds_return_t rc, const std::string& what);

// Owner of one DDS entity handle (participant, topic, reader, writer, waitset, condition...).
// Deleting a participant deletes its children; deleting a child first is fine too.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t h, const std::string& what) : h_(check(h, what)) {}
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& o) noexcept : h_(std::exchange(o.h_, 0)) {}
  Entity& operator=(Entity&& o) noexcept {
    if (this != &o) {
      reset();
      h_ = std::exchange(o.h_, 0);
    }
    return *this;
  }
  ~Entity() { reset(); }
  void reset() {
    if (h_ > 0) dds_delete(h_);
    h_ = 0;
  }
  dds_entity_t get() const { return h_; }
  explicit operator bool() const { return h_ > 0; }

 private:
  dds_entity_t h_ = 0;
};

// Owner of a dds_qos_t.
class Qos {
 public:
  Qos() : q_(dds_create_qos()) {}
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
  ~Qos() { dds_delete_qos(q_); }
  dds_qos_t* get() const { return q_; }

 private:
  dds_qos_t* q_;
};

// QoS profiles used by the service's topics.
enum class Profile {
  kCommand,  // reliable, volatile, keep-all (submit, cancel, assignments)
  kState,    // reliable, transient-local, keep-last 1 per instance (status, results)
  kBulk,     // reliable, volatile, keep-all, 10 s max blocking (tensor chunks)
  kLog,      // reliable, transient-local, keep-last 512 (log lines)
};
void apply_profile(Qos& q, Profile p);

struct DomainConfig {
  int domain = 0;
  std::string config_file;  // Cyclone XML; empty: CYCLONEDDS_URI or Cyclone's defaults
};
// The command line sets it with --dds-config FILE and --domain N (transport/service_options.h).

// A participant on its own domain instance (created from the XML file when given).
class Participant {
 public:
  explicit Participant(const DomainConfig& cfg);
  dds_entity_t get() const { return participant_.get(); }
  int domain() const { return domain_id_; }

 private:
  int domain_id_ = 0;
  Entity domain_;  // dds_create_domain's handle (when a config file was given)
  Entity participant_;
};

Entity make_topic(const Participant& p, const dds_topic_descriptor_t* desc, const char* name,
                  Profile profile);
// A publisher / subscriber in the given partitions (DDS wildcards allowed for subscribers).
Entity make_publisher(const Participant& p, const std::vector<std::string>& partitions);
Entity make_subscriber(const Participant& p, const std::vector<std::string>& partitions);
Entity make_publisher(const Participant& p, const std::string& partition);
Entity make_subscriber(const Participant& p, const std::string& partition);
Entity make_writer(dds_entity_t publisher, const Entity& topic, Profile profile);
Entity make_reader(dds_entity_t subscriber, const Entity& topic, Profile profile);

// Takes (or reads) everything available from a reader through a loan and hands each sample to
// fn(const T& sample, const dds_sample_info_t& info). Invalid samples (instance state changes)
// are handed over too: check info.valid_data.
template <typename T, typename Fn>
int drain(dds_entity_t reader, Fn&& fn, bool take = true) {
  constexpr int kMax = 64;
  int total = 0;
  for (;;) {
    void* ptrs[kMax] = {nullptr};
    dds_sample_info_t infos[kMax];
    const dds_return_t n = take ? dds_take(reader, ptrs, infos, kMax, kMax)
                                : dds_read(reader, ptrs, infos, kMax, kMax);
    check(n, take ? "dds_take" : "dds_read");
    if (n == 0) return total;
    try {
      for (dds_return_t i = 0; i < n; ++i) fn(*static_cast<const T*>(ptrs[i]), infos[i]);
    } catch (...) {
      dds_return_loan(reader, ptrs, n);
      throw;
    }
    check(dds_return_loan(reader, ptrs, n), "dds_return_loan");
    total += n;
    if (n < kMax || !take) return total;
  }
}

// Writes one sample; a timeout (a reader that does not keep up) is reported as DdsError.
void write(const Entity& writer, const void* sample, const std::string& what);

// Waits until `writer` matches at least `n` readers or the deadline passes; returns the count.
int wait_matched(const Entity& writer, int n, std::chrono::milliseconds deadline);

// A waitset with a guard condition for wake-ups (shutdown) and read conditions on readers.
class Waitset {
 public:
  explicit Waitset(const Participant& p);
  // Triggers on any sample or instance state change not yet taken.
  void attach_reader(dds_entity_t reader);
  // Wakes the waiting thread (safe from any thread).
  void wake();
  // Waits at most `timeout`; returns the number of triggered conditions (0 on timeout).
  int wait(std::chrono::milliseconds timeout);
  dds_entity_t guard() const { return guard_.get(); }

 private:
  Entity ws_;
  Entity guard_;
  std::vector<Entity> conditions_;
};

// Small helpers for C strings in samples: never null, bounded.
inline std::string str(const char* s) {
  return s ? std::string(s) : std::string();
}
// Pointer for a sample's char* field (the sample never outlives `s`).
inline char* cstr(const std::string& s) {
  return const_cast<char*>(s.c_str());
}

}  // namespace laof::service
