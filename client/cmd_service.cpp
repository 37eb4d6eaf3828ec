// DDS client commands: submit, status, watch, workers, cancel, results, logs.
// Every command takes --dds-config FILE, --domain N, --partition NS (see deploy/dds/) and
// --timeout S (how long to wait for the coordinator, default 10).
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <memory>
#include <stdexcept>
#include <thread>
#include <vector>

#include "coordinator/journal.h"
#include "io/files.h"
#include "io/json.h"
#include "jobs/job_spec.h"
#include "options.h"
#include "transport/client_session.h"
#include "transport/service_options.h"

namespace laof::cli {
namespace {

using namespace std::chrono_literals;
using service::AdmissionMsg;
using service::ClientSession;
using service::JobResultMsg;
using service::JobStatusMsg;

struct Opts {
  service::ServiceArgs svc;
  std::chrono::milliseconds timeout{10000};
  bool json = false, wait = false;
  std::string worker;
  std::string client;  // --client ID ("" : client_id's default)
  std::vector<std::string> positional;
};

// The client id submissions and cancels carry: --client, else $LAOF_CLIENT, else
// "<user>@<host>". The coordinator makes the submitter the job's owner, who alone (with its
// --admin ids) may cancel it. Without DDS Security the id is only a claim; with per-client
// identities (deploy/security/make-pki.sh --clients) it must match the identity's partition.
std::string client_id(const Opts& o) {
  if (!o.client.empty()) return o.client;
  if (const char* c = std::getenv("LAOF_CLIENT"); c != nullptr && *c != 0) return c;
  const char* user = std::getenv("USER");
  char host[64] = {0};
  gethostname(host, sizeof host - 1);
  return std::string(user != nullptr && *user != 0 ? user : "uid" + std::to_string(getuid())) +
         "@" + host;
}

// One line of --json output (io/json.h: compact, keys in this order).
io::Json status_json(const JobStatusMsg& s) {
  return {{"job", s.job_id},
          {"name", s.name},
          {"kind", to_string(s.kind)},
          {"state", to_string(s.state)},
          {"stage", s.stage},
          {"step", s.step},
          {"total", s.total},
          {"loss", io::significant(s.loss, 9)},
          {"samples_per_s", io::rounded(s.samples_per_s, 3)},
          {"eta_s", io::rounded(s.eta_s, 1)},
          {"updated_ms", s.updated_ms},
          {"message", s.message},
          {"waiting_for", s.waiting_for},
          {"owner", s.owner}};
}

// The job's details (JSON from the coordinator) are embedded as they are.
io::Json result_json(const JobResultMsg& r) {
  return {{"job", r.job_id},
          {"state", to_string(r.state)},
          {"steps", r.steps},
          {"final_loss", io::significant(r.final_loss, 9)},
          {"params_sha256", r.params_sha256},
          {"checkpoint", r.checkpoint},
          {"details", r.details_json.empty()
                          ? io::Json::object()
                          : io::parse_json(r.details_json, "the details of job " + r.job_id)}};
}

std::string fmt_eta(double s) {
  if (!(s >= 0) || s > 1e7) return "--:--";
  const long t = static_cast<long>(s + 0.5);
  char b[32];
  if (t >= 3600)
    std::snprintf(b, sizeof b, "%ld:%02ld:%02ld", t / 3600, t / 60 % 60, t % 60);
  else
    std::snprintf(b, sizeof b, "%02ld:%02ld", t / 60, t % 60);
  return b;
}

std::unique_ptr<ClientSession> connect(const Opts& o, bool need_coordinator) {
  auto s = std::make_unique<ClientSession>(o.svc, client_id(o));
  if (!s->wait_coordinator(o.timeout) && need_coordinator)
    throw std::runtime_error("no coordinator answered on domain " +
                             std::to_string(o.svc.dds.domain) + ", partition '" + o.svc.ns +
                             "' within " + std::to_string(o.timeout.count() / 1000) +
                             " s (check --dds-config / CYCLONEDDS_URI, --domain, --partition)");
  s->settle(2000ms);
  return s;
}

// Polls until pred() holds or the deadline passes (transient-local history arrives shortly
// after the writers match); returns pred().
bool await_state(ClientSession& s, const std::function<bool()>& pred,
                 std::chrono::milliseconds deadline = 3000ms) {
  const auto end = std::chrono::steady_clock::now() + deadline;
  for (;;) {
    s.poll();
    if (pred() || std::chrono::steady_clock::now() >= end) return pred();
    std::this_thread::sleep_for(20ms);
  }
}

// Prints progress until the job ends; returns its exit code (0 = done).
int watch_job(ClientSession& s, const std::string& job, bool quiet_json) {
  const bool tty = isatty(1) != 0 && !quiet_json;
  std::string last_line;
  for (;;) {
    s.poll();
    auto it = s.jobs().find(job);
    if (it != s.jobs().end()) {
      const JobStatusMsg& st = it->second;
      char line[512];
      const double frac =
          st.total > 0 ? static_cast<double>(st.step) / static_cast<double>(st.total) : 0;
      std::string bar;
      if (tty) {
        const int w = 24, filled = static_cast<int>(frac * w);
        bar = "[" + std::string(static_cast<size_t>(filled), '#') +
              std::string(static_cast<size_t>(w - filled), '.') + "] ";
      }
      if (st.kind == service::JobKind::kTraining)
        std::snprintf(
            line, sizeof line, "%s%s %s %s step %lld/%lld loss %.4f %.0f samples/s ETA %s%s%s",
            bar.c_str(), st.job_id.c_str(), to_string(st.state).c_str(),
            st.stage.empty() ? "-" : st.stage.c_str(), static_cast<long long>(st.step),
            static_cast<long long>(st.total), static_cast<double>(st.loss), st.samples_per_s,
            fmt_eta(st.eta_s).c_str(), st.message.empty() ? "" : "  ", st.message.c_str());
      else if (st.kind == service::JobKind::kPpo)  // progress in iterations
        std::snprintf(line, sizeof line,
                      "%s%s ppo %s %s iteration %lld/%lld loss %.4f %.0f env steps/s ETA %s%s%s",
                      bar.c_str(), st.job_id.c_str(), to_string(st.state).c_str(),
                      st.stage.empty() ? "-" : st.stage.c_str(), static_cast<long long>(st.step),
                      static_cast<long long>(st.total), static_cast<double>(st.loss),
                      st.samples_per_s, fmt_eta(st.eta_s).c_str(), st.message.empty() ? "" : "  ",
                      st.message.c_str());
      else  // flow / dataset / evaluation jobs: tasks (parts, then merges)
        std::snprintf(line, sizeof line, "%s%s %s %s %s tasks %lld/%lld ETA %s%s%s", bar.c_str(),
                      st.job_id.c_str(), to_string(st.kind).c_str(), to_string(st.state).c_str(),
                      st.stage.empty() ? "-" : st.stage.c_str(), static_cast<long long>(st.step),
                      static_cast<long long>(st.total), fmt_eta(st.eta_s).c_str(),
                      st.message.empty() ? "" : "  ", st.message.c_str());
      if (!quiet_json && line != last_line) {
        if (tty)
          std::printf("\r\033[K%s", line);
        else
          std::printf("%s\n", line);
        std::fflush(stdout);
        last_line = line;
      }
      if (service::terminal(st.state)) {
        if (tty) std::printf("\n");
        return st.state == service::JobState::kDone ? 0 : 1;
      }
    }
    std::this_thread::sleep_for(200ms);
  }
}

int submit(const Opts& o) {
  if (o.positional.empty())
    throw std::invalid_argument("usage: laof submit JOB.textproto [key=value ...] [--wait]");
  proto::JobSpec spec = jobs::parse_spec(io::read_file(o.positional[0]));
  jobs::apply_overrides(spec,
                        std::vector<std::string>(o.positional.begin() + 1, o.positional.end()));
  jobs::make_paths_absolute(spec);
  auto s = connect(o, true);
  char host[64] = {0};
  gethostname(host, sizeof host - 1);
  std::string h;
  for (char c : std::string(host))
    if (std::isalnum(static_cast<unsigned char>(c)) || c == '-') h += c;
  service::SubmitMsg m;
  m.request_id = h + "-" + std::to_string(getpid()) + "-" + std::to_string(service::now_ms());
  m.client = client_id(o);
  m.spec_text = jobs::spec_text(spec);
  const JobStatusMsg st = s->submit_and_wait_ack(m, o.timeout);
  if (st.state == service::JobState::kRejected) {
    if (o.json)
      io::print_line(status_json(st));
    else
      std::fprintf(stderr, "rejected: %s\n", st.message.c_str());
    return 1;
  }
  const std::string job = st.job_id;
  if (!o.json) std::printf("submitted %s (%s)\n", job.c_str(), to_string(st.state).c_str());
  if (!o.wait) {
    if (o.json) io::print_line(status_json(st));
    return 0;
  }
  const int rc = watch_job(*s, job, o.json);
  for (int i = 0; i < 50 && !s->results().count(job) && rc == 0; ++i) {
    std::this_thread::sleep_for(100ms);
    s->poll();
  }
  if (auto r = s->results().find(job); r != s->results().end()) {
    if (o.json)
      io::print_line(result_json(r->second));
    else if (spec.has_training())
      std::printf("result: %lld steps, final loss %.6f, params sha256 %s\n",
                  static_cast<long long>(r->second.steps),
                  static_cast<double>(r->second.final_loss), r->second.params_sha256.c_str());
    else
      std::printf("result: %lld tasks, outputs in %s\n%s\n",
                  static_cast<long long>(r->second.steps), r->second.checkpoint.c_str(),
                  r->second.details_json.c_str());
  } else if (auto j = s->jobs().find(job); j != s->jobs().end()) {
    if (o.json)
      io::print_line(status_json(j->second));
    else
      std::fprintf(stderr, "%s: %s %s\n", job.c_str(), to_string(j->second.state).c_str(),
                   j->second.message.c_str());
  }
  return rc;
}

int status(const Opts& o) {
  auto s = connect(o, true);
  if (!o.positional.empty())
    await_state(*s, [&] { return s->jobs().count(o.positional[0]) > 0; });
  else
    await_state(
        *s, [] { return false; }, 300ms);
  std::vector<const JobStatusMsg*> shown;
  for (const auto& [id, st] : s->jobs())
    if (o.positional.empty() || o.positional[0] == id) shown.push_back(&st);
  if (!o.positional.empty() && shown.empty())
    throw std::runtime_error("no job '" + o.positional[0] + "' on this coordinator");
  if (o.json) {
    if (!o.positional.empty()) {
      io::print_line(status_json(*shown[0]));
    } else {
      io::Json all = io::Json::array();
      for (const JobStatusMsg* st : shown) all.push_back(status_json(*st));
      io::print_line(all);
    }
    return 0;
  }
  std::printf("%-28s %-10s %-9s %-13s %-10s %-16s %s\n", "JOB", "KIND", "STATE", "STEP", "LOSS",
              "OWNER", "MESSAGE");
  for (const JobStatusMsg* st : shown) {
    char step[32];
    std::snprintf(step, sizeof step, "%lld/%lld", static_cast<long long>(st->step),
                  static_cast<long long>(st->total));
    std::printf("%-28s %-10s %-9s %-13s %-10.5f %-16s %s\n", st->job_id.c_str(),
                to_string(st->kind).c_str(), to_string(st->state).c_str(), step,
                static_cast<double>(st->loss), st->owner.empty() ? "-" : st->owner.c_str(),
                st->message.c_str());
  }
  return 0;
}

int results(const Opts& o) {
  if (o.positional.empty()) throw std::invalid_argument("usage: laof results JOB [--json]");
  auto s = connect(o, true);
  const std::string& job = o.positional[0];
  await_state(*s, [&] { return s->results().count(job) > 0; });
  auto r = s->results().find(job);
  if (r == s->results().end()) {
    auto j = s->jobs().find(job);
    if (j == s->jobs().end()) throw std::runtime_error("no job '" + job + "' on this coordinator");
    if (o.json)
      io::print_line(status_json(j->second));
    else
      std::fprintf(stderr, "%s has no result: %s %s\n", job.c_str(),
                   to_string(j->second.state).c_str(), j->second.message.c_str());
    return 1;
  }
  if (o.json) {
    io::print_line(result_json(r->second));
  } else {
    std::printf(
        "job            %s\nstate          %s\nsteps          %lld\nfinal loss     %.6f\n"
        "params sha256  %s\ncheckpoint     %s\ndetails        %s\n",
        job.c_str(), to_string(r->second.state).c_str(), static_cast<long long>(r->second.steps),
        static_cast<double>(r->second.final_loss), r->second.params_sha256.c_str(),
        r->second.checkpoint.c_str(), r->second.details_json.c_str());
  }
  return 0;
}

// Each worker with its throughput and the coordinator's admission: "yes", "refused" (the
// reason follows the table) or "?" (no coordinator has decided on it yet).
int workers(const Opts& o) {
  auto s = connect(o, false);
  std::this_thread::sleep_for(500ms);
  s->poll();
  auto admission = [&](const std::string& id) -> const AdmissionMsg* {
    auto it = s->admissions().find(id);
    return it == s->admissions().end() ? nullptr : &it->second;
  };
  if (o.json) {
    io::Json all = io::Json::array();
    for (const auto& [id, w] : s->workers()) {
      const AdmissionMsg* a = admission(id);
      all.push_back({{"worker", id},
                     {"host", w.host},
                     {"pid", w.pid},
                     {"threads", w.threads},
                     {"state", w.state},
                     {"job", w.job_id},
                     {"tasks_done", w.tasks_done},
                     {"shards_per_s", io::rounded(w.shards_per_s, 3)},
                     {"mean_shard_ms", io::rounded(w.mean_shard_ms, 3)},
                     {"bytes_in", w.bytes_in},
                     {"bytes_out", w.bytes_out},
                     {"bytes_in_per_s", io::whole_number(w.bytes_in_per_s)},
                     {"bytes_out_per_s", io::whole_number(w.bytes_out_per_s)},
                     {"numerics_fingerprint", w.numerics_fingerprint},
                     {"admitted", a ? io::Json(a->admitted) : io::Json(nullptr)},
                     {"refused", a ? a->reason : ""}});
    }
    io::print_line(all);
    return 0;
  }
  // SHARD/S and MS/SHARD over the last 30 s; IN/OUT MB: tensor payload since the worker started.
  std::printf("%-24s %-16s %-8s %-8s %-6s %-10s %-8s %-9s %-9s %-9s %-8s %-17s %s\n", "WORKER",
              "HOST", "PID", "THREADS", "STATE", "TASKS", "SHARD/S", "MS/SHARD", "IN_MB", "OUT_MB",
              "ADMITTED", "FINGERPRINT", "JOB");
  std::vector<std::string> refused;
  for (const auto& [id, w] : s->workers()) {
    const AdmissionMsg* a = admission(id);
    const char* admitted = !a ? "?" : a->admitted ? "yes" : "refused";
    if (a && !a->admitted) refused.push_back(id + ": " + a->reason);
    const std::string fp = w.numerics_fingerprint.substr(0, 16);
    std::printf("%-24s %-16s %-8d %-8d %-6s %-10lld %-8.2f %-9.1f %-9.2f %-9.2f %-8s %-17s %s\n",
                id.c_str(), w.host.c_str(), w.pid, w.threads, to_string(w.state).c_str(),
                static_cast<long long>(w.tasks_done), w.shards_per_s, w.mean_shard_ms,
                static_cast<double>(w.bytes_in) / 1e6, static_cast<double>(w.bytes_out) / 1e6,
                admitted, fp.empty() ? "-" : fp.c_str(), w.job_id.c_str());
  }
  for (const std::string& r : refused) std::printf("refused %s\n", r.c_str());
  return 0;
}

int cancel(const Opts& o) {
  if (o.positional.empty()) throw std::invalid_argument("usage: laof cancel JOB");
  auto s = connect(o, true);
  const std::string& job = o.positional[0];
  if (!await_state(*s, [&] { return s->jobs().count(job) > 0; }))
    throw std::runtime_error("no job '" + job + "' on this coordinator");
  const std::string me = client_id(o);
  const size_t seen_logs = s->logs().size();  // a refusal is a new log line of the job
  s->cancel({job, me});
  const auto end = std::chrono::steady_clock::now() + o.timeout;
  while (std::chrono::steady_clock::now() < end) {
    s->poll();
    for (size_t i = seen_logs; i < s->logs().size(); ++i) {
      const service::LogMsg& l = s->logs()[i];
      if (l.job_id == job && l.source == "coordinator" &&
          l.text.starts_with("cancel from '" + me + "' refused")) {
        std::fprintf(stderr, "%s: %s\n", job.c_str(), l.text.c_str());
        return 1;
      }
    }
    const auto& st = s->jobs().at(job);
    if (service::terminal(st.state)) {
      std::printf("%s: %s%s%s\n", job.c_str(), to_string(st.state).c_str(),
                  st.message.empty() ? "" : " - ", st.message.c_str());
      return st.state == service::JobState::kCancelled ? 0 : 1;
    }
    std::this_thread::sleep_for(100ms);
  }
  throw std::runtime_error("the coordinator did not confirm the cancel within the timeout");
}

int logs(const Opts& o) {
  if (o.positional.empty()) throw std::invalid_argument("usage: laof logs JOB [--worker ID]");
  auto s = connect(o, true);
  await_state(
      *s, [] { return false; }, 500ms);
  static const char* levels[] = {"trace", "debug", "info", "warn", "error", "critical", "off"};
  for (const auto& l : s->logs()) {
    if (l.job_id != o.positional[0]) continue;
    if (!o.worker.empty() && l.source != o.worker) continue;
    const time_t t = static_cast<time_t>(l.time_ms / 1000);
    struct tm tm {};
    localtime_r(&t, &tm);
    char ts[32];
    std::strftime(ts, sizeof ts, "%H:%M:%S", &tm);
    std::printf("%s.%03lld %-12s %-5s %s\n", ts, static_cast<long long>(l.time_ms % 1000),
                l.source.c_str(), levels[l.level >= 0 && l.level < 7 ? l.level : 2],
                l.text.c_str());
  }
  return 0;
}

int run_service(const std::string& name, const Opts& o) {
  if (name == "submit") return submit(o);
  if (name == "status") return status(o);
  if (name == "watch") {
    if (o.positional.empty()) throw std::invalid_argument("usage: laof watch JOB");
    auto s = connect(o, true);
    if (!await_state(*s, [&] { return s->jobs().count(o.positional[0]) > 0; }))
      throw std::runtime_error("no job '" + o.positional[0] + "' on this coordinator");
    return watch_job(*s, o.positional[0], false);
  }
  if (name == "workers") return workers(o);
  if (name == "cancel") return cancel(o);
  if (name == "results") return results(o);
  if (name == "logs") return logs(o);
  throw std::invalid_argument("unknown service command '" + name + "'");
}

}  // namespace

void add_service_commands(CLI::App& laof, Command& run) {
  struct Spec {
    const char* name;
    const char* help;
    const char* positional;  // "" for none
    const char* positional_help;
    bool json, wait, worker;
  };
  static const Spec kCommands[] = {
      {"submit", "submit a job spec to the coordinator", "JOB.textproto key=value",
       "the job spec, then key=value overrides of its fields", true, true, false},
      {"status", "the coordinator's jobs, or one job", "JOB", "only this job", true, false, false},
      {"watch", "follow a job's progress until it ends", "JOB", "the job", false, false, false},
      {"workers", "the workers, their throughput and admission", "", "", true, false, false},
      {"cancel", "cancel a job", "JOB", "the job", false, false, false},
      {"results", "a finished job's result", "JOB", "the job", true, false, false},
      {"logs", "a job's log lines", "JOB", "the job", false, false, true},
  };
  for (const Spec& c : kCommands) {
    auto o = std::make_shared<Opts>();
    CLI::App& sub = *laof.add_subcommand(c.name, std::string(c.help) + " (over DDS)");
    service::add_service_options(sub, o->svc);
    sub.add_option_function<double>(
           "--timeout",
           [o](double s) { o->timeout = std::chrono::milliseconds(static_cast<int64_t>(s * 1e3)); },
           "seconds to wait for the coordinator")
        ->type_name("S")
        ->default_str("10");
    if (c.json) sub.add_flag("--json", o->json, "JSON output");
    if (c.wait)
      sub.add_flag("--wait", o->wait, "follow the job until it ends, then print its result");
    sub.add_option("--client", o->client,
                   "the client id to act as (default: $LAOF_CLIENT, else user@host): the "
                   "submitter owns the job and only it or a coordinator --admin may cancel it; "
                   "with a per-client DDS Security identity it must be that identity's id")
        ->type_name("ID");
    if (c.worker)
      sub.add_option("--worker", o->worker, "only this worker's lines")->type_name("ID");
    if (*c.positional != 0) {
      CLI::Option* p =
          sub.add_option(c.positional, o->positional, c.positional_help)->default_str("");
      if (std::string(c.name) == "status")
        p->expected(0, 1);
      else if (std::string(c.name) == "submit")
        p->required();
      else
        p->required()->expected(1);
    }
    sub.callback([&run, o, name = std::string(c.name)] {
      run = [o, name] { return run_service(name, *o); };
    });
  }
}

}  // namespace laof::cli
