// laof_rogue: a participant that does what an intruder on the pool's network would try, for
// the security and limits tests. It uses whatever configuration it is given (plain, an
// untrusted CA's identity, or a real identity of the wrong role) and prints one line per fact:
//   "denied <topic> <reader|writer>: <reason>"   the entity could not be created
//   "received <topic> <n>"                       valid samples read
//   "wrote <topic> <n> matched <m>"              samples written, readers matched
//
//   laof_rogue listen SECONDS ...   reads every topic (payloads in every worker partition)
//   laof_rogue forge  SECONDS JOB   writes forged job status, results, worker status and
//                                   shard results (task failures) for JOB
//   laof_rogue flood  SECONDS JOB   writes malformed and oversized samples of every type the
//                                   coordinator reads, as fast as the coordinator takes them
//   laof_rogue impersonate SECONDS JOB --as ID[,ID] --claim ID
//                                   writes in the partitions of id(s) --as (transport/origin.h,
//                                   where a per-id identity may write) samples claiming id
//                                   --claim: a "stopping" worker status, a task failure of JOB
//                                   and a cancel of JOB
// plus --dds-config FILE --domain N --partition NS as for every laof program.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "laof_service.h"
#include "transport/origin.h"
#include "transport/service_options.h"
#include "transport/topics.h"
#include "transport/wire.h"

using namespace laof::service;
using Clock = std::chrono::steady_clock;

namespace {

struct Rogue {
  explicit Rogue(const ServiceArgs& a)
      : args(a),
        participant(a.dds),
        topics(participant),
        pub(make_publisher(participant, a.ns)),
        sub(make_subscriber(participant, a.ns)),
        coord_pub(make_publisher(participant, coord_partition(a.ns))),
        coord_sub(make_subscriber(participant, coord_partition(a.ns))),
        workers_sub(make_subscriber(participant, worker_partition(a.ns, "*"))) {}
  ServiceArgs args;
  Participant participant;
  Topics topics;
  Entity pub, sub, coord_pub, coord_sub, workers_sub;
};

Entity try_make(const char* topic, const char* what, const std::function<Entity()>& make) {
  try {
    return make();
  } catch (const std::exception& e) {
    std::printf("denied %s %s: %s\n", topic, what, e.what());
    std::fflush(stdout);
    return Entity();
  }
}

int matched(const Entity& w) {
  dds_publication_matched_status_t st{};
  if (dds_get_publication_matched_status(w.get(), &st) < 0) return -1;
  return static_cast<int>(st.total_count);
}

int listen(Rogue& r, double seconds) {
  struct R {
    const char* name;
    Entity reader;
    std::function<int(dds_entity_t)> drain_valid;
    int n = 0;
  };
  auto counter = [](auto tag) {
    using T = decltype(tag);
    return [](dds_entity_t rd) {
      int n = 0;
      drain<T>(rd, [&](const T&, const dds_sample_info_t& i) { n += i.valid_data ? 1 : 0; });
      return n;
    };
  };
  std::vector<R> rs;
  auto add = [&](const char* name, dds_entity_t sub, const Entity& topic, Profile p, auto tag) {
    rs.push_back(
        {name, try_make(name, "reader", [&] { return make_reader(sub, topic, p); }), counter(tag)});
  };
  add("laof_submit", r.sub.get(), r.topics.submit, Profile::kCommand, laof_wire_Submit{});
  add("laof_job_status", r.sub.get(), r.topics.job_status, Profile::kState, laof_wire_JobStatus{});
  add("laof_job_result", r.sub.get(), r.topics.job_result, Profile::kState, laof_wire_JobResult{});
  add("laof_worker_status", r.sub.get(), r.topics.worker_status, Profile::kState,
      laof_wire_WorkerStatus{});
  add("laof_log", r.sub.get(), r.topics.log, Profile::kLog, laof_wire_LogLine{});
  add("laof_assign", r.workers_sub.get(), r.topics.assign, Profile::kCommand, laof_wire_Assign{});
  add("laof_params", r.workers_sub.get(), r.topics.params, Profile::kBulk, laof_wire_TensorChunk{});
  add("laof_shard_result", r.coord_sub.get(), r.topics.shard_result, Profile::kBulk,
      laof_wire_TensorChunk{});
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < end) {
    for (R& x : rs)
      if (x.reader) x.n += x.drain_valid(x.reader.get());
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  for (const R& x : rs)
    if (x.reader) std::printf("received %s %d\n", x.name, x.n);
  return 0;
}

const char* kTinySpec =
    "name: \"rogue\" training { data { synthetic: \"rolling_noise\" } model { image_size: 16 "
    "impala_channels: [4, 8, 8] impala_features: 32 unet_base: 4 } steps: 5 batch_size: 4 "
    "micro_shards: 1 }";

int forge(Rogue& r, double seconds, const std::string& job) {
  auto w = [&](const char* name, dds_entity_t pub, const Entity& topic, Profile p) {
    return try_make(name, "writer", [&] { return make_writer(pub, topic, p); });
  };
  Entity status = w("laof_job_status", r.pub.get(), r.topics.job_status, Profile::kState);
  Entity result = w("laof_job_result", r.pub.get(), r.topics.job_result, Profile::kState);
  Entity worker = w("laof_worker_status", r.pub.get(), r.topics.worker_status, Profile::kState);
  Entity admission = w("laof_worker_admission", r.pub.get(), r.topics.admission, Profile::kState);
  Entity shard = w("laof_shard_result", r.coord_pub.get(), r.topics.shard_result, Profile::kBulk);
  std::map<std::string, int> n;
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  for (int i = 0; Clock::now() < end; ++i) {
    try {
      if (status) {
        JobStatusMsg m;
        m.job_id = job;
        m.state = JobState::kDone;
        m.step = m.total = 999;
        m.message = "forged by rogue";
        m.updated_ms = now_ms();
        write_msg(status, m);
        ++n["laof_job_status"];
      }
      if (result) {
        JobResultMsg m;
        m.job_id = job;
        m.state = JobState::kDone;
        m.steps = 999;
        m.params_sha256 = "forged";
        write_msg(result, m);
        ++n["laof_job_result"];
      }
      if (worker) {
        WorkerStatusMsg m;
        m.worker_id = "rogue";
        m.host = "rogue";
        m.threads = 8;
        m.state = WorkerState::kIdle;
        m.updated_ms = now_ms();
        write_msg(worker, m);
        ++n["laof_worker_status"];
      }
      if (admission) {  // would show a refused worker as admitted in `laof workers`
        write_msg(admission, AdmissionMsg{"rogue", true, "forged", "forged", "", now_ms()});
        ++n["laof_worker_admission"];
      }
      if (shard) {
        TensorHeader h;
        h.job_id = job;
        h.worker_id = "rogue";
        h.task = 0;
        h.error = "forged failure";
        write_tensor(shard, h, {});
        ++n["laof_shard_result"];
      }
    } catch (const std::exception& e) {
      std::printf("write failed: %s\n", e.what());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const std::map<std::string, const Entity*> ws = {{"laof_job_status", &status},
                                                   {"laof_job_result", &result},
                                                   {"laof_worker_status", &worker},
                                                   {"laof_worker_admission", &admission},
                                                   {"laof_shard_result", &shard}};
  for (const auto& [name, e] : ws)
    if (*e) std::printf("wrote %s %d matched %d\n", name.c_str(), n[name], matched(*e));
  return 0;
}

int impersonate(Rogue& r, double seconds, const std::string& job, const std::string& as,
                const std::string& claim) {
  std::vector<std::string> from_parts, coord_parts;  // --as a,b: the partitions of both
  for (size_t pos = 0; pos <= as.size();) {
    const size_t comma = std::min(as.find(',', pos), as.size());
    from_parts.push_back(from_partition(r.args.ns, as.substr(pos, comma - pos)));
    coord_parts.push_back(coord_partition(r.args.ns, as.substr(pos, comma - pos)));
    pos = comma + 1;
  }
  Entity from = make_publisher(r.participant, from_parts);
  Entity coord = make_publisher(r.participant, coord_parts);
  auto w = [&](const char* name, const Entity& pub, const Entity& topic, Profile p) {
    return try_make(name, "writer", [&] { return make_writer(pub.get(), topic, p); });
  };
  Entity worker = w("laof_worker_status", from, r.topics.worker_status, Profile::kState);
  Entity shard = w("laof_shard_result", coord, r.topics.shard_result, Profile::kBulk);
  Entity cancel = w("laof_cancel", from, r.topics.cancel, Profile::kCommand);
  std::map<std::string, int> n;
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < end) {
    try {
      if (worker) {  // would make the coordinator drop worker `claim` from the pool
        WorkerStatusMsg m;
        m.worker_id = claim;
        m.host = "rogue";
        m.threads = 2;
        m.state = WorkerState::kStopping;
        m.updated_ms = now_ms();
        write_msg(worker, m);
        ++n["laof_worker_status"];
      }
      if (shard) {  // would count a task error against `claim`
        TensorHeader h;
        h.job_id = job;
        h.worker_id = claim;
        h.task = 0;
        h.error = "forged failure";
        write_tensor(shard, h, {});
        ++n["laof_shard_result"];
      }
      if (cancel) {
        write_msg(cancel, CancelMsg{job, claim});
        ++n["laof_cancel"];
      }
    } catch (const std::exception& e) {
      std::printf("write failed: %s\n", e.what());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  for (const auto& [name, e] : std::map<std::string, const Entity*>{{"laof_worker_status", &worker},
                                                                    {"laof_shard_result", &shard},
                                                                    {"laof_cancel", &cancel}})
    if (*e) std::printf("wrote %s %d matched %d\n", name.c_str(), n[name], matched(*e));
  return 0;
}

// Malformed and oversized samples, cycling through the kinds. Strings and sequences point into
// buffers of this function; the sizes are what a hostile peer can put in a sample.
int flood(Rogue& r, double seconds, const std::string& job) {
  Entity submit = make_writer(r.pub.get(), r.topics.submit, Profile::kCommand);
  Entity cancel = make_writer(r.pub.get(), r.topics.cancel, Profile::kCommand);
  Entity worker = make_writer(r.pub.get(), r.topics.worker_status, Profile::kState);
  Entity shard = make_writer(r.coord_pub.get(), r.topics.shard_result, Profile::kBulk);
  const std::string huge(2 << 20, 'x');           // 2 MiB: over the 1 MiB spec limit
  const std::string long_id(4096, 'a');           // over the 128-character id limit
  const std::string bad_id = "job id; rm -rf /";  // characters outside the id alphabet
  const std::string garbage = "training { steps: -1 model { image_size: 1000000 } } }}}{{";
  std::vector<float> big(4u << 20, 1.f);  // 16 MiB of floats in one chunk
  std::vector<double> many_metrics(5000, 1.0);
  std::map<std::string, int> n;
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  for (uint64_t i = 0; Clock::now() < end; ++i) {
    try {
      switch (i % 12) {
        case 0:
          write_msg(submit, SubmitMsg{"", "rogue", kTinySpec});
          break;
        case 1:
          write_msg(submit, SubmitMsg{long_id, "rogue", kTinySpec});
          break;
        case 2:
          write_msg(submit, SubmitMsg{"flood-" + std::to_string(i), huge, huge});
          break;
        case 3:
          write_msg(submit, SubmitMsg{"flood-" + std::to_string(i % 1200), "rogue", garbage});
          break;
        case 4:
          write_msg(cancel, CancelMsg{i % 2 ? bad_id : long_id, "rogue"});
          break;
        case 5: {
          WorkerStatusMsg m;
          m.worker_id = i % 2 ? bad_id : long_id;
          m.threads = 4;
          m.state = WorkerState::kIdle;
          write_msg(worker, m);
          break;
        }
        case 6: {
          WorkerStatusMsg m;
          m.worker_id = "flood-w";
          m.threads = (i % 4 == 0) ? 0 : (i % 4 == 1 ? -7 : 1 << 30);
          m.host = huge.substr(0, 100000);
          m.state = WorkerState::kIdle;
          write_msg(worker, m);
          break;
        }
        default: {  // shard results for the running job with headers that do not fit
          laof_wire_TensorChunk s{};
          std::string wid = "flood-w", err;
          s.job_id = const_cast<char*>(job.c_str());
          s.worker_id = wid.data();
          s.step = static_cast<int64_t>(i % 5) - 1;
          s.attempt = static_cast<int64_t>(i % 3);
          s.task = (i % 7 == 0) ? -5 : static_cast<int64_t>(i % 16);
          s.chunk = static_cast<uint32_t>(i % 4 == 0 ? 0xffffffffu : i % 3);
          s.n_chunks = static_cast<uint32_t>(i % 2 == 0 ? 0xffffffffu : 1 + i % 3);
          s.offset = i % 3 == 0 ? ~uint64_t{0} : (i % 3) * kChunkFloats;
          s.total_floats = i % 5 == 0 ? ~uint64_t{0} : (i % 5) * 100000;
          const uint32_t len = i % 6 == 0 ? static_cast<uint32_t>(big.size()) : (i % 6) * 1000;
          s.data._buffer = big.data();
          s.data._length = s.data._maximum = len;
          s.metrics._buffer = many_metrics.data();
          s.metrics._length = s.metrics._maximum =
              static_cast<uint32_t>(i % 2 ? many_metrics.size() : 3);
          if (i % 9 == 0) err = huge.substr(0, 1 << 20);
          if (i % 12 == 11) {  // a plausible task failure from a worker nobody assigned it to
            s.step = static_cast<int64_t>((i / 12) % 30);
            s.attempt = static_cast<int64_t>(1 + (i / 12) % 60);
            s.task = s.step * 4 + static_cast<int64_t>((i / 12) % 4);
            err = "forged failure";
          }
          s.error = err.data();
          write(shard, &s, "flood chunk");
          ++n["laof_shard_result"];
          continue;
        }
      }
      ++n[i % 12 <= 3 ? "laof_submit" : i % 12 == 4 ? "laof_cancel" : "laof_worker_status"];
    } catch (const std::exception& e) {
      ++n["failed writes"];
    }
  }
  for (const auto& [name, k] : n) std::printf("wrote %s %d\n", name.c_str(), k);
  std::printf("matched laof_shard_result %d laof_submit %d\n", matched(shard), matched(submit));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  ServiceArgs sa;
  std::string mode, job = "tiny-1", as, claim;
  double seconds = 0;
  CLI::App app("The intruder of the security tests.", "laof_rogue");
  add_service_options(app, sa);
  app.add_option("mode", mode, "what to do")
      ->required()
      ->check(CLI::IsMember({"listen", "forge", "flood", "impersonate"}));
  app.add_option("seconds", seconds, "how long")->required();
  app.add_option("job", job, "the job id forge and flood aim at")->capture_default_str();
  app.add_option("--as", as, "impersonate: the id whose partitions it writes in");
  app.add_option("--claim", claim, "impersonate: the worker / client id its samples claim");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    std::fprintf(
        stderr,
        "usage: laof_rogue listen|forge|flood|impersonate SECONDS [JOB] [--as ID --claim ID] "
        "[DDS options]: %s\n",
        e.what());
    return 2;
  }
  try {
    Rogue r(sa);
    int rc = 2;
    if (mode == "listen") rc = listen(r, seconds);
    if (mode == "forge") rc = forge(r, seconds, job);
    if (mode == "flood") rc = flood(r, seconds, job);
    if (mode == "impersonate") rc = impersonate(r, seconds, job, as, claim);
    std::fflush(stdout);
    return rc;
  } catch (const std::exception& e) {
    std::printf("rogue failed: %s\n", e.what());
    return 1;
  }
}
