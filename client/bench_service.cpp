// `laof bench service`: the service on loopback, all figures from the same run:
//   - step time of one training job with 1 worker and with 2 workers;
//   - the share of step time the coordinator spends aggregating (shard-ordered reduction +
//     optimizer step; target <= 10 %);
//   - parameter-sync MB/s (the assignment, written just before params | buffers, arrives at a
//     worker -> the worker holds all of them, timed by the worker on its own clock, so the
//     figure means the same across hosts; the median over the steps, and the mean)
//     next to ddsperf pub/sub on the same configuration, with samples of the whole tensor's
//     size and of the chunk size the service sends (1 MiB), each with glibc's default
//     allocator settings and with the service's (service/allocator.h); ratios use the faster.
// One JSON line per figure. Options: --quick, --steps N, --dds-config FILE, --domain N.
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "commands.h"
#include "jobs/job_spec.h"
#include "service/allocator.h"
#include "service/client_session.h"
#include "service/journal.h"
#include "service/process.h"
#include "service/wire.h"

namespace laof::cli {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

std::string find_config() {
  std::error_code ec;
  fs::path dir = fs::read_symlink("/proc/self/exe", ec).parent_path();
  for (int i = 0; i < 5 && !dir.empty(); ++i, dir = dir.parent_path())
    if (fs::exists(dir / "deploy/dds/loopback.xml", ec))
      return (dir / "deploy/dds/loopback.xml").string();
  if (fs::exists("deploy/dds/loopback.xml", ec))
    return fs::absolute("deploy/dds/loopback.xml").string();
  throw std::runtime_error("cannot find deploy/dds/loopback.xml; pass --dds-config FILE");
}

double field(const std::string& json, const std::string& key) {
  const std::string k = "\"" + key + "\":";
  const size_t p = json.find(k);
  if (p == std::string::npos) return 0.0;
  return std::atof(json.c_str() + p + k.size());
}

// Megabytes per second of a ddsperf sub (median of its per-second reports after the first).
// `kept` runs both ddsperf processes with the allocator settings the coordinator and workers
// use (service/allocator.h), through glibc's tunables.
double ddsperf_mb_s(const std::string& config, int domain, uint64_t bytes, int seconds,
                    const std::string& dir, bool kept) {
  const std::string uri = "file://" + config;
  setenv("CYCLONEDDS_URI", uri.c_str(), 1);
  if (kept) {
    const std::string t =
        "glibc.malloc.mmap_threshold=" + std::to_string(service::kMmapThresholdBytes) +
        ":glibc.malloc.trim_threshold=" + std::to_string(service::kTrimBytes);
    setenv("GLIBC_TUNABLES", t.c_str(), 1);
  }
  const std::string d = std::to_string(domain), dur = std::to_string(seconds + 1);
  // One log per run (Child appends), and only that size's lines are read.
  const std::string tag = std::to_string(bytes) + (kept ? "-kept" : "");
  const std::string log = dir + "/ddsperf-sub-" + tag + ".log";
  service::Child sub = service::Child::spawn({"ddsperf", "-i", d, "-D", dur, "sub"}, log);
  std::this_thread::sleep_for(300ms);
  service::Child pub = service::Child::spawn(
      {"ddsperf", "-i", d, "-D", std::to_string(seconds), "pub", "size", std::to_string(bytes)},
      dir + "/ddsperf-pub-" + tag + ".log");
  pub.wait(std::chrono::seconds(seconds + 10));
  sub.wait(std::chrono::seconds(seconds + 10));
  unsetenv("CYCLONEDDS_URI");
  unsetenv("GLIBC_TUNABLES");
  std::istringstream in(service::read_file(log));
  const std::string size = " size " + std::to_string(bytes) + " ";
  std::vector<double> mbits;
  for (std::string line; std::getline(in, line);) {
    const size_t r = line.find(" kS/s ");
    if (line.find(size) == std::string::npos || r == std::string::npos) continue;
    mbits.push_back(std::atof(line.c_str() + r + 6));
  }
  if (mbits.size() > 1) mbits.erase(mbits.begin());
  if (mbits.empty()) return 0.0;
  std::sort(mbits.begin(), mbits.end());
  return mbits[mbits.size() / 2] / 8.0;
}

// ddsperf at one sample size with glibc's default allocator settings and with ours; the
// comparison uses the faster of the two, the strictest reference.
struct Reference {
  double plain = 0.0, kept = 0.0;
  double best() const { return std::max(plain, kept); }
};
Reference ddsperf_reference(const std::string& config, int domain, uint64_t bytes, int seconds,
                            const std::string& dir) {
  Reference r;
  r.plain = ddsperf_mb_s(config, domain, bytes, seconds, dir, false);
  r.kept = ddsperf_mb_s(config, domain, bytes, seconds, dir, true);
  return r;
}

}  // namespace

int bench_service(const Args& args) {
  bool quick = false;
  int steps = 0;
  std::string config;
  int domain = 90 + static_cast<int>(getpid() % 50);
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--quick")
      quick = true;
    else if (args[i] == "--steps" && i + 1 < args.size())
      steps = std::stoi(args[++i]);
    else if (args[i] == "--dds-config" && i + 1 < args.size())
      config = args[++i];
    else if (args[i] == "--domain" && i + 1 < args.size())
      domain = std::stoi(args[++i]);
    else
      throw std::invalid_argument("laof bench service: unknown option '" + args[i] + "'");
  }
  if (steps <= 0) steps = quick ? 15 : 40;
  if (config.empty()) config = find_config();
  const std::string dir =
      (fs::temp_directory_path() / ("laof-bench-" + std::to_string(getpid()))).string();
  service::make_dirs(dir);
  service::ServiceArgs sa;
  sa.dds.config_file = config;
  sa.dds.domain = domain;
  sa.ns = "bench" + std::to_string(getpid());
  std::vector<std::string> dds = {"--dds-config",         config,        "--domain",
                                  std::to_string(domain), "--partition", sa.ns};
  auto argv = [&](std::vector<std::string> v) {
    v.insert(v.end(), dds.begin(), dds.end());
    return v;
  };
  service::Child coord = service::Child::spawn(
      argv({service::find_program("laof-coordinator"), "--state", dir + "/state"}),
      dir + "/coordinator.log");
  std::vector<service::Child> workers;
  service::ClientSession s(sa);
  if (!s.wait_coordinator(15s))
    throw std::runtime_error("bench: the coordinator did not come up (logs in " + dir + ")");
  // A model with a few MB of parameters so that parameter sync is measurable.
  const std::string spec_text = R"(name: "bench" training {
      data { synthetic: "rolling_noise" }
      model { method: "laof" image_size: 32 impala_channels: [16, 32, 32] impala_features: 256 unet_base: 8 }
      optim { lr: 0.001 warmup_steps: 5 }
      batch_size: 16 micro_shards: 4 seed: 1 })";
  std::string details[2];
  for (int n = 1; n <= 2; ++n) {
    workers.push_back(service::Child::spawn(argv({service::find_program("laof-worker"), "--name",
                                                  "bench-w" + std::to_string(n), "--threads", "2"}),
                                            dir + "/w" + std::to_string(n) + ".log"));
    const auto wend = std::chrono::steady_clock::now() + 15s;
    while (std::chrono::steady_clock::now() < wend) {
      s.poll();
      if (static_cast<int>(s.workers().size()) >= n) break;
      std::this_thread::sleep_for(50ms);
    }
    std::this_thread::sleep_for(500ms);
    proto::JobSpec spec = jobs::parse_spec(spec_text);
    spec.mutable_training()->set_steps(steps);
    service::SubmitMsg m{"bench-" + std::to_string(getpid()) + "-" + std::to_string(n), "bench",
                         jobs::spec_text(spec)};
    s.submit(m);
    std::string job;
    const auto end = std::chrono::steady_clock::now() + 600s;
    for (;;) {
      if (std::chrono::steady_clock::now() > end)
        throw std::runtime_error("bench: job timed out (logs in " + dir + ")");
      s.poll();
      const service::JobStatusMsg* st = s.find_request(m.request_id);
      if (st != nullptr) {
        job = st->job_id;
        if (st->state == "rejected" || st->state == "failed")
          throw std::runtime_error("bench job " + st->state + ": " + st->message);
        if (st->state == "done" && s.results().count(job)) break;
      }
      std::this_thread::sleep_for(50ms);
    }
    details[n - 1] = s.results().at(job).details_json;
  }
  const double param_floats =
      field(details[0], "param_floats") + field(details[0], "buffer_floats");
  const auto bytes = static_cast<uint64_t>(param_floats * 4);
  for (int n = 1; n <= 2; ++n) {
    const std::string& d = details[n - 1];
    std::printf(
        "{\"figure\":\"service_step\",\"workers\":%d,\"steps\":%d,\"step_ms\":%.2f,\"aggregate_"
        "ms\":%.3f,"
        "\"aggregate_share\":%.4f,\"aggregate_target\":0.10,\"param_send_ms\":%.2f,\"param_bytes\":"
        "%llu}\n",
        n, steps, field(d, "step_ms"), field(d, "aggregate_ms"), field(d, "aggregate_share"),
        field(d, "param_send_ms"), static_cast<unsigned long long>(bytes));
  }
  for (auto& w : workers) w.signal(SIGTERM);
  coord.signal(SIGTERM);
  for (auto& w : workers) w.wait(5s);
  coord.wait(5s);
  const int secs = quick ? 3 : 5;
  const Reference ddsperf = ddsperf_reference(config, domain, bytes, secs, dir);
  const uint64_t chunk_bytes = service::kChunkFloats * 4;
  const Reference chunk = ddsperf_reference(config, domain, chunk_bytes, secs, dir);
  const double sync1 = field(details[0], "param_sync_median_mb_s"),
               sync2 = field(details[1], "param_sync_median_mb_s");
  auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
  std::printf(
      "{\"figure\":\"param_sync\",\"sample_bytes\":%llu,\"sync_mb_s_1_worker\":%.1f,"
      "\"sync_mb_s_2_workers\":%.1f,\"sync_mean_mb_s_1_worker\":%.1f,\"ddsperf_mb_s\":%.1f,"
      "\"ddsperf_kept_alloc_mb_s\":%.1f,\"ratio_1_worker\":%.3f,\"chunk_bytes\":%llu,"
      "\"ddsperf_chunk_mb_s\":%.1f,\"ddsperf_chunk_kept_alloc_mb_s\":%.1f,"
      "\"ratio_1_worker_vs_chunk\":%.3f,\"target_ratio\":0.70}\n",
      static_cast<unsigned long long>(bytes), sync1, sync2, field(details[0], "param_sync_mb_s"),
      ddsperf.plain, ddsperf.kept, ratio(sync1, ddsperf.best()),
      static_cast<unsigned long long>(chunk_bytes), chunk.plain, chunk.kept,
      ratio(sync1, chunk.best()));
  fs::remove_all(dir);
  return 0;
}

}  // namespace laof::cli
