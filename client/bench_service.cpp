// `laof bench service`: the service on loopback, all figures from the same run:
//   - for each worker count of --workers (default 1,2,4): step time of one training job, and
//     the tensor bytes per step in and out of the coordinator (counted by the coordinator where
//     it writes the parameters and reads the shard results) and of the busiest worker (the
//     workers' own counters, worker status bytes_in/bytes_out, the job's difference), each
//     also as a multiple of the parameter bytes (4 * param_floats); next to the exact traffic
//     of today's star topology (coordinator/cost_model.h: star_traffic);
//   - a per-byte cost model fitted from those runs (coordinator/cost_model.h: fit_cost_model) and
//     its step time at 16 / 64 / 256 workers (one micro-shard each) on 10 and 100 GbE;
//   - the share of step time the coordinator spends aggregating (shard-ordered reduction +
//     optimizer step; target <= 10 %);
//   - parameter-sync MB/s (the assignment, written just before params | buffers, arrives at a
//     worker -> the worker holds all of them, timed by the worker on its own clock, so the
//     figure means the same across hosts; the median over the steps, and the mean)
//     next to ddsperf pub/sub on the same configuration, with samples of the whole tensor's
//     size and of the chunk size the service sends (1 MiB), each with glibc's default
//     allocator settings and with the service's (sys/allocator.h); ratios use the faster.
// One JSON line per figure. Options: --quick, --steps N, --workers LIST (ascending, e.g.
// 1,2,4,8), --model small|19m (small: 0.77 M parameters at 32 px; 19m: the default laof model,
// 19.3 M parameters at 64 px), --micro-shards N (default 8), --reduce-ranges R (the sharded
// reduction, issue 14: R > 1 ranges with owner workers instead of the star), --no-ddsperf,
// --dds-config FILE, --domain N. Byte counts are exact; "matches_star":false says tasks were
// sent twice (a worker late or lost), and the logs are then kept. With --reduce-ranges the
// traffic is set against the steady-state model (cost_model.h: sharded_traffic; the measured
// figures also hold the one-off hand-over of the ranges and the final states, spread over the
// steps) and each process's in and out against 3x the parameter bytes (`within_3x`); a
// worker's out counts each parameter range it publishes once per other worker that reads it
// (unicast on loopback). Times are not exact (and not asserted anywhere).
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "coordinator/cost_model.h"
#include "coordinator/journal.h"
#include "io/files.h"
#include "io/json.h"
#include "jobs/job_spec.h"
#include "options.h"
#include "sys/allocator.h"
#include "sys/process.h"
#include "transport/client_session.h"
#include "transport/wire.h"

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

// A number of a job's details; 0 when the details do not have it.
double field(const io::Json& details, const std::string& key) {
  const io::Json* v = io::find_member(details, key);
  return v != nullptr && v->is_number() ? v->get<double>() : 0.0;
}

// Megabytes per second of a ddsperf sub (median of its per-second reports after the first).
// `kept` runs both ddsperf processes with the allocator settings the coordinator and workers
// use (sys/allocator.h), through glibc's tunables.
double ddsperf_mb_s(const std::string& config, int domain, uint64_t bytes, int seconds,
                    const std::string& dir, bool kept) {
  const std::string uri = "file://" + config;
  setenv("CYCLONEDDS_URI", uri.c_str(), 1);
  if (kept) {
    const std::string t =
        "glibc.malloc.mmap_threshold=" + std::to_string(sys::kMmapThresholdBytes) +
        ":glibc.malloc.trim_threshold=" + std::to_string(sys::kTrimBytes);
    setenv("GLIBC_TUNABLES", t.c_str(), 1);
  }
  const std::string d = std::to_string(domain), dur = std::to_string(seconds + 1);
  // One log per run (sys::Child appends), and only that size's lines are read.
  const std::string tag = std::to_string(bytes) + (kept ? "-kept" : "");
  const std::string log = dir + "/ddsperf-sub-" + tag + ".log";
  sys::Child sub = sys::Child::spawn({"ddsperf", "-i", d, "-D", dur, "sub"}, log);
  std::this_thread::sleep_for(300ms);
  sys::Child pub = sys::Child::spawn(
      {"ddsperf", "-i", d, "-D", std::to_string(seconds), "pub", "size", std::to_string(bytes)},
      dir + "/ddsperf-pub-" + tag + ".log");
  pub.wait(std::chrono::seconds(seconds + 10));
  sub.wait(std::chrono::seconds(seconds + 10));
  unsetenv("CYCLONEDDS_URI");
  unsetenv("GLIBC_TUNABLES");
  std::istringstream in(io::read_file(log));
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

// The bench workers' status once every one of them has announced itself after `since_ms`
// (wall clock; workers announce every second), so their byte totals include everything
// they did before then.
std::map<std::string, service::WorkerStatusMsg> fresh_statuses(service::ClientSession& s, size_t n,
                                                               int64_t since_ms,
                                                               const std::string& dir) {
  const auto end = std::chrono::steady_clock::now() + 15s;
  while (std::chrono::steady_clock::now() < end) {
    s.poll();
    std::map<std::string, service::WorkerStatusMsg> got;
    for (const auto& [id, w] : s.workers())
      if (id.rfind("bench-w", 0) == 0 && w.updated_ms > since_ms) got[id] = w;
    if (got.size() >= n) return got;
    std::this_thread::sleep_for(50ms);
  }
  throw std::runtime_error("bench: no fresh worker status (logs in " + dir + ")");
}

struct Run {
  int workers = 0;
  io::Json details;                        // the job's details (JSON from the coordinator)
  uint64_t worker_in = 0, worker_out = 0;  // busiest worker, whole job
  std::string busiest;
  uint64_t max_in = 0, max_out = 0;  // the most any worker received, sent (whole job)
};

struct ServiceBenchOptions {
  bool quick = false, run_ddsperf = true;
  int steps = 0, micro_shards = 8, reduce_ranges = 0;
  std::string config, model = "small";
  std::vector<int> counts = {1, 2, 4};
  int domain = 90 + static_cast<int>(getpid() % 50);
};

int bench_service(ServiceBenchOptions opts) {
  const bool quick = opts.quick, run_ddsperf = opts.run_ddsperf;
  int steps = opts.steps;
  const int micro_shards = opts.micro_shards, domain = opts.domain;
  const int ranges = opts.reduce_ranges;
  const bool ranged = ranges > 1;
  std::string config = opts.config;
  const std::string model = opts.model;
  const std::vector<int>& counts = opts.counts;
  for (size_t i = 1; i < counts.size(); ++i)
    if (counts[i] <= counts[i - 1]) throw std::invalid_argument("--workers: ascending counts");
  // batch_size 2 per micro-shard.
  std::string model_text;
  if (model == "small")  // a few MB of parameters so that parameter sync is measurable
    model_text =
        R"(method: "laof" image_size: 32 impala_channels: [16, 32, 32] impala_features: 256 unet_base: 8)";
  else if (model == "19m")  // the default laof model: 19.3 M parameters at 64 px
    model_text = R"(method: "laof")";
  else
    throw std::invalid_argument("laof bench service: --model small|19m");
  if (micro_shards <= 0 || micro_shards > 64)
    throw std::invalid_argument("laof bench service: --micro-shards in 1..64");
  if (steps <= 0) steps = model == "small" ? (quick ? 10 : 20) : (quick ? 2 : 4);
  if (config.empty()) config = find_config();
  const std::string dir =
      (fs::temp_directory_path() / ("laof-bench-" + std::to_string(getpid()))).string();
  io::make_dirs(dir);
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
  sys::Child coord =
      sys::Child::spawn(argv({sys::find_program("laof-coordinator"), "--state", dir + "/state"}),
                        dir + "/coordinator.log");
  std::vector<sys::Child> workers;
  service::ClientSession s(sa);
  if (!s.wait_coordinator(15s))
    throw std::runtime_error("bench: the coordinator did not come up (logs in " + dir + ")");
  const std::string spec_text =
      "name: \"bench\" training { data { synthetic: \"rolling_noise\" } "
      "model { " +
      model_text +
      " } optim { lr: 0.001 warmup_steps: 5 } batch_size: " + std::to_string(2 * micro_shards) +
      " micro_shards: " + std::to_string(micro_shards) +
      (ranged ? " reduce_ranges: " + std::to_string(ranges) : std::string()) + " seed: 1 }";
  const int threads = 2;  // per worker
  std::vector<Run> runs;
  int64_t last_done_ms = 0;
  for (const int n : counts) {
    while (static_cast<int>(workers.size()) < n) {
      const std::string name = "bench-w" + std::to_string(workers.size() + 1);
      workers.push_back(sys::Child::spawn(argv({sys::find_program("laof-worker"), "--name", name,
                                                "--threads", std::to_string(threads)}),
                                          dir + "/" + name + ".log"));
    }
    const auto wend = std::chrono::steady_clock::now() + 30s;
    while (std::chrono::steady_clock::now() < wend) {
      s.poll();
      if (static_cast<int>(s.workers().size()) >= n) break;
      std::this_thread::sleep_for(50ms);
    }
    std::this_thread::sleep_for(500ms);
    const auto before = fresh_statuses(s, static_cast<size_t>(n), last_done_ms, dir);
    proto::JobSpec spec = jobs::parse_spec(spec_text);
    spec.mutable_training()->set_steps(steps);
    service::SubmitMsg m{"bench-" + std::to_string(getpid()) + "-" + std::to_string(n), "bench",
                         jobs::spec_text(spec)};
    const auto end = std::chrono::steady_clock::now() + 1200s;
    const std::string job = s.submit_and_wait_ack(m, 1200s).job_id;
    for (;;) {
      if (std::chrono::steady_clock::now() > end)
        throw std::runtime_error("bench: job timed out (logs in " + dir + ")");
      s.poll();
      const service::JobStatusMsg& st = s.jobs().at(job);
      if (st.state == service::JobState::kRejected || st.state == service::JobState::kFailed)
        throw std::runtime_error("bench job " + to_string(st.state) + ": " + st.message);
      if (st.state == service::JobState::kDone && s.results().count(job)) break;
      std::this_thread::sleep_for(50ms);
    }
    last_done_ms = service::now_ms();
    const auto after = fresh_statuses(s, static_cast<size_t>(n), last_done_ms, dir);
    Run r;
    r.workers = n;
    r.details = io::parse_json(s.results().at(job).details_json, "the details of job " + job);
    for (const auto& [id, w] : after) {
      const auto b = before.find(id);
      const uint64_t in = w.bytes_in - (b == before.end() ? 0 : b->second.bytes_in);
      const uint64_t out = w.bytes_out - (b == before.end() ? 0 : b->second.bytes_out);
      r.max_in = std::max(r.max_in, in);
      r.max_out = std::max(r.max_out, out);
      if (r.busiest.empty() || in + out > r.worker_in + r.worker_out) {
        r.busiest = id;
        r.worker_in = in;
        r.worker_out = out;
      }
    }
    runs.push_back(r);
  }
  for (auto& w : workers) w.signal(SIGTERM);
  coord.signal(SIGTERM);
  for (auto& w : workers) w.wait(5s);
  coord.wait(5s);

  const io::Json& d0 = runs[0].details;
  const auto params = static_cast<uint64_t>(field(d0, "param_floats"));
  const auto buffers = static_cast<uint64_t>(field(d0, "buffer_floats"));
  const auto stats = static_cast<uint64_t>(field(d0, "stats_floats"));
  const uint64_t bytes = (params + buffers) * 4, param_bytes = params * 4;
  auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
  const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  std::vector<service::CostSample> samples;
  bool resent = false;
  for (const Run& r : runs) {
    const io::Json& d = r.details;
    const double steps_run = std::max(1.0, field(d, "steps") - field(d, "resumed_from"));
    const double cin = field(d, "coordinator_bytes_in") / steps_run,
                 cout = field(d, "coordinator_bytes_out") / steps_run,
                 win = static_cast<double>(r.worker_in) / steps_run,
                 wout = static_cast<double>(r.worker_out) / steps_run;
    const service::StepTraffic star =
        service::star_traffic(r.workers, micro_shards, params + buffers, params + stats);
    // Anything above the star's traffic is tasks sent twice (a worker late past the step
    // timeout or lost, on a busy host): the byte counts are then not the topology's.
    const bool exact =
        cin == static_cast<double>(star.coord_in) && cout == static_cast<double>(star.coord_out) &&
        win == static_cast<double>(star.worker_in) && wout == static_cast<double>(star.worker_out);
    if (!ranged) resent = resent || !exact;
    const auto x_params = [&](double v) {
      return io::rounded(ratio(v, static_cast<double>(param_bytes)), 3);
    };
    io::Json line = {{"figure", "service_traffic"},
                     {"model", model},
                     {"workers", r.workers},
                     {"micro_shards", micro_shards},
                     {"param_floats", params},
                     {"buffer_floats", buffers},
                     {"stats_floats", stats},
                     {"steps", steps},
                     {"step_ms", io::rounded(field(d, "step_ms"), 2)},
                     {"shard_compute_ms", io::rounded(field(d, "shard_compute_ms"), 2)},
                     {"coordinator_in_bytes_per_step", io::whole_number(cin)},
                     {"coordinator_out_bytes_per_step", io::whole_number(cout)},
                     {"coordinator_in_x_params", x_params(cin)},
                     {"coordinator_out_x_params", x_params(cout)},
                     {"busiest_worker", r.busiest},
                     {"busiest_worker_in_bytes_per_step", io::whole_number(win)},
                     {"busiest_worker_out_bytes_per_step", io::whole_number(wout)},
                     {"busiest_worker_in_x_params", x_params(win)},
                     {"busiest_worker_out_x_params", x_params(wout)},
                     {"star_coordinator_in", star.coord_in},
                     {"star_coordinator_out", star.coord_out},
                     {"star_worker_in", star.worker_in},
                     {"star_worker_out", star.worker_out},
                     {"matches_star", exact}};
    const double max_in = static_cast<double>(r.max_in) / steps_run,
                 max_out = static_cast<double>(r.max_out) / steps_run;
    if (ranged) {  // the sharded reduction against its steady-state model and the 3x goal
      const service::StepTraffic m =
          service::sharded_traffic(r.workers, micro_shards, ranges, params, buffers, stats, false);
      const double most = std::max({cin, cout, max_in, max_out});
      line.erase("matches_star");
      line["reduce_ranges"] = ranges;
      line["model_coordinator_in"] = m.coord_in;
      line["model_coordinator_out"] = m.coord_out;
      line["model_worker_in"] = m.worker_in;
      line["model_worker_out"] = m.worker_out;
      line["max_worker_in_x_params"] = x_params(max_in);
      line["max_worker_out_x_params"] = x_params(max_out);
      line["max_process_x_params"] = x_params(most);
      line["within_3x"] = most <= 3.0 * static_cast<double>(param_bytes);
    }
    io::print_line(line);
    service::CostSample c;
    c.workers = r.workers;
    c.micro_shards = micro_shards;
    c.parallel = std::min({r.workers * threads, micro_shards, cores});
    c.step_ms = field(d, "step_ms");
    c.shard_ms = field(d, "shard_compute_ms");
    c.aggregate_ms = field(d, "aggregate_ms");
    c.coord_in = static_cast<uint64_t>(cin);
    c.coord_out = static_cast<uint64_t>(cout);
    c.worker_in = static_cast<uint64_t>(max_in);
    c.worker_out = static_cast<uint64_t>(max_out);
    samples.push_back(c);
  }
  const double first_step_ms = field(runs[0].details, "step_ms");
  for (const Run& r : runs) {
    const io::Json& d = r.details;
    io::print_line({{"figure", "service_step"},
                    {"workers", r.workers},
                    {"reduce_ranges", std::max(1, ranges)},
                    {"steps", steps},
                    {"step_ms", io::rounded(field(d, "step_ms"), 2)},
                    // Against the first worker count of this run (same host, same sitting).
                    {"speedup_vs_" + std::to_string(runs[0].workers) + "_workers",
                     io::rounded(ratio(first_step_ms, field(d, "step_ms")), 3)},
                    {"aggregate_ms", io::rounded(field(d, "aggregate_ms"), 3)},
                    {"aggregate_share", io::rounded(field(d, "aggregate_share"), 4)},
                    {"aggregate_target", 0.10},
                    {"param_send_ms", io::rounded(field(d, "param_send_ms"), 2)},
                    {"param_bytes", bytes}});
  }
  // The model (coordinator/cost_model.h), fitted on this host's loopback runs:
  //   step_ms = waves * shard_ms + aggregate_ms + busiest process's bytes * ms_per_byte
  //             + its busier direction / link,
  // predicted for W workers with one micro-shard each (waves = 1; the same per-shard batch),
  // the star's traffic for that W (or, with --reduce-ranges, the sharded reduction's with W
  // ranges, unicast and multicast), and the link's nominal rate (10 GbE: 1.25e9 B/s).
  const service::CostModel cm = service::fit_cost_model(samples);
  io::print_line({{"figure", "service_cost_model"},
                  {"model", model},
                  {"formula",
                   "step_ms = waves * shard_ms + aggregate_ms + busiest_bytes * ms_per_byte + "
                   "busiest_direction / link"},
                  {"topology", ranged ? "sharded reduction" : "star"},
                  {"shard_ms", io::rounded(cm.shard_ms, 3)},
                  {"aggregate_ms", io::rounded(cm.aggregate_ms, 3)},
                  {"ns_per_byte", io::rounded(cm.ms_per_byte * 1e6, 4)},
                  {"parallel_shards_here", samples.empty() ? 0 : samples.back().parallel}});
  for (const int w : {16, 64, 256})
    for (const bool multicast : {false, true}) {
      if (multicast && !ranged) continue;
      const service::StepTraffic t =
          ranged ? service::sharded_traffic(w, w, w, params, buffers, stats, multicast)
                 : service::star_traffic(w, w, params + buffers, params + stats);
      for (const auto& [link, rate] : {std::pair<const char*, double>{"10GbE", 1.25e9},
                                       std::pair<const char*, double>{"100GbE", 12.5e9}}) {
        io::Json line = {
            {"figure", "service_step_model"},
            {"model", model},
            {"workers", w},
            {"micro_shards", w},
            {"link", link},
            {"coordinator_in_bytes_per_step", t.coord_in},
            {"coordinator_out_bytes_per_step", t.coord_out},
            {"busiest_worker_bytes_per_step", t.worker_in + t.worker_out},
            {"step_ms", io::rounded(service::predict_step_ms(cm, t, 1, rate), 1)},
            {"link_ms",
             io::rounded(1e3 * static_cast<double>(service::busiest_direction(t)) / rate, 1)}};
        if (ranged) {
          line["reduce_ranges"] = w;
          line["multicast"] = multicast;
        }
        io::print_line(line);
      }
    }
  std::fflush(stdout);
  if (resent)
    std::fprintf(stderr,
                 "bench: traffic above the star's (tasks sent twice: see the coordinator's "
                 "log); logs kept in %s\n",
                 dir.c_str());
  if (!run_ddsperf || ranged) {  // (with ranges the coordinator sends no parameters)
    if (!resent) fs::remove_all(dir);
    return 0;
  }
  const int secs = quick ? 3 : 5;
  const Reference ddsperf = ddsperf_reference(config, domain, bytes, secs, dir);
  const uint64_t chunk_bytes = service::kChunkFloats * 4;
  const Reference chunk = ddsperf_reference(config, domain, chunk_bytes, secs, dir);
  const double sync1 = field(d0, "param_sync_median_mb_s"),
               sync2 = runs.size() > 1 ? field(runs[1].details, "param_sync_median_mb_s") : 0.0;
  const std::string w1 = std::to_string(runs[0].workers),
                    w2 = std::to_string(runs.size() > 1 ? runs[1].workers : 0);
  io::print_line(
      {{"figure", "param_sync"},
       {"sample_bytes", bytes},
       {"sync_mb_s_" + w1 + "_worker", io::rounded(sync1, 1)},
       {"sync_mb_s_" + w2 + "_workers", io::rounded(sync2, 1)},
       {"sync_mean_mb_s_" + w1 + "_worker", io::rounded(field(d0, "param_sync_mb_s"), 1)},
       {"ddsperf_mb_s", io::rounded(ddsperf.plain, 1)},
       {"ddsperf_kept_alloc_mb_s", io::rounded(ddsperf.kept, 1)},
       {"ratio_1_worker", io::rounded(ratio(sync1, ddsperf.best()), 3)},
       {"chunk_bytes", chunk_bytes},
       {"ddsperf_chunk_mb_s", io::rounded(chunk.plain, 1)},
       {"ddsperf_chunk_kept_alloc_mb_s", io::rounded(chunk.kept, 1)},
       {"ratio_1_worker_vs_chunk", io::rounded(ratio(sync1, chunk.best()), 3)},
       {"target_ratio", 0.70}});
  if (!resent) fs::remove_all(dir);
  return 0;
}

}  // namespace

void add_bench_service(CLI::App& bench, Command& run) {
  auto o = std::make_shared<ServiceBenchOptions>();
  CLI::App& svc = *bench.add_subcommand(
      "service", "the service on loopback: step time, traffic, cost model, parameter sync");
  svc.add_flag("--quick", o->quick, "a short run");
  svc.add_flag_callback(
      "--no-ddsperf", [o] { o->run_ddsperf = false; }, "skip the ddsperf reference");
  svc.add_option("--steps", o->steps, "training steps per run (default: by --model and --quick)")
      ->type_name("N")
      ->default_str("");
  svc.add_option("--workers", o->counts, "ascending worker counts, comma-separated")
      ->type_name("LIST")
      ->delimiter(',')
      ->check(CLI::Range(1, 64));
  svc.add_option("--model", o->model,
                 "small: 0.77 M parameters at 32 px; 19m: the default laof model at 64 px")
      ->check(CLI::IsMember({"small", "19m"}));
  svc.add_option("--micro-shards", o->micro_shards, "micro-shards per step")
      ->type_name("N")
      ->check(CLI::Range(1, 64));
  svc.add_option("--reduce-ranges", o->reduce_ranges,
                 "the sharded reduction: R > 1 ranges of the parameters, each reduced and "
                 "stepped by an owner worker (default: the star through the coordinator)")
      ->type_name("R")
      ->check(CLI::Range(0, 1024));
  svc.add_option("--dds-config", o->config, "Cyclone DDS XML (default: deploy/dds/loopback.xml)")
      ->type_name("FILE");
  svc.add_option("--domain", o->domain, "DDS domain id (default: 90 + pid % 50)")
      ->type_name("N")
      ->default_str("");
  svc.callback([&run, o] { run = [o] { return bench_service(*o); }; });
}

}  // namespace laof::cli
