#include "demo_cluster.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <thread>

#include "jobs/job_spec.h"

namespace laof::cli {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::atomic<bool> g_interrupted{false};

void on_signal(int) {
  g_interrupted.store(true);
}

std::string find_binary(const std::string& sub, const std::string& name) {
  if (const char* d = std::getenv("LAOF_BIN_DIR")) {
    for (const fs::path& p : {fs::path(d) / name, fs::path(d) / sub / name})
      if (fs::exists(p)) return p.string();
  }
  const fs::path self = fs::read_symlink("/proc/self/exe").parent_path();
  for (const fs::path& p : {self / name, self.parent_path() / sub / name})
    if (fs::exists(p)) return p.string();
  throw std::runtime_error("cannot find " + name + " next to " + self.string() +
                           " (build it, or set LAOF_BIN_DIR)");
}

}  // namespace

bool interrupted() {
  return g_interrupted.load();
}

void install_interrupt_handler() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

pid_t LocalCluster::spawn(const std::vector<std::string>& argv, const std::string& log) {
  std::vector<char*> cargv;
  for (const std::string& a : argv) cargv.push_back(const_cast<char*>(a.c_str()));
  cargv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork failed: " + std::string(std::strerror(errno)));
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, 1);
      dup2(fd, 2);
      ::close(fd);
    }
    setpgid(0, 0);  // Ctrl-C in the terminal reaches the demo, which stops the children
    execv(cargv[0], cargv.data());
    _exit(127);
  }
  pids_.push_back(pid);
  return pid;
}

LocalCluster::LocalCluster(const std::string& log_dir, int workers, int threads,
                           const std::string& dds_config) {
  fs::create_directories(log_dir + "/state");
  args_.dds.config_file = dds_config;
  args_.dds.domain = 100 + static_cast<int>(getpid() % 100);
  args_.ns = "demo-" + std::to_string(getpid());
  const std::vector<std::string> dds = {"--dds-config", dds_config,
                                        "--domain",     std::to_string(args_.dds.domain),
                                        "--partition",  args_.ns};
  std::vector<std::string> coord = {find_binary("server", "laof-coordinator"), "--state",
                                    log_dir + "/state", "--max-jobs", "4"};
  coord.insert(coord.end(), dds.begin(), dds.end());
  spawn(coord, log_dir + "/coordinator.log");
  const std::string worker = find_binary("workers", "laof-worker");
  for (int i = 1; i <= workers; ++i) {
    std::vector<std::string> w = {worker, "--name", "w" + std::to_string(i), "--threads",
                                  std::to_string(threads)};
    w.insert(w.end(), dds.begin(), dds.end());
    spawn(w, log_dir + "/w" + std::to_string(i) + ".log");
  }
  session_ = std::make_unique<service::ClientSession>(args_);
  std::this_thread::sleep_for(200ms);
  int st = 0;
  if (waitpid(pids_[0], &st, WNOHANG) == pids_[0]) {
    pids_.erase(pids_.begin());
    throw std::runtime_error("the coordinator exited at once (log: " + log_dir +
                             "/coordinator.log)");
  }
  if (!session_->wait_coordinator(20000ms))
    throw std::runtime_error("the coordinator did not answer within 20 s (log: " + log_dir +
                             "/coordinator.log)");
  const auto end = std::chrono::steady_clock::now() + 20s;
  for (;;) {
    session_->poll();
    if (static_cast<int>(session_->workers().size()) >= workers) break;
    if (std::chrono::steady_clock::now() > end)
      throw std::runtime_error("only " + std::to_string(session_->workers().size()) + " of " +
                               std::to_string(workers) + " workers announced themselves in 20 s");
    std::this_thread::sleep_for(100ms);
  }
}

void LocalCluster::stop() {
  session_.reset();
  for (pid_t p : pids_) kill(p, SIGTERM);
  const auto end = std::chrono::steady_clock::now() + 10s;
  for (pid_t p : pids_) {
    int st = 0;
    while (waitpid(p, &st, WNOHANG) == 0) {
      if (std::chrono::steady_clock::now() > end) {
        kill(p, SIGKILL);
        waitpid(p, &st, 0);
        break;
      }
      std::this_thread::sleep_for(20ms);
    }
  }
  pids_.clear();
}

LocalCluster::~LocalCluster() {
  stop();
}

std::vector<JobOutcome> run_jobs(LocalCluster& c, const std::vector<proto::JobSpec>& specs,
                                 std::chrono::seconds deadline,
                                 const std::function<void(const std::string&)>& progress) {
  service::ClientSession& s = c.session();
  std::vector<std::string> ids;  // the jobs, as the coordinator acknowledged them
  for (size_t i = 0; i < specs.size(); ++i) {
    proto::JobSpec spec = specs[i];
    jobs::make_paths_absolute(spec);
    service::SubmitMsg m;
    m.request_id = "demo-" + std::to_string(getpid()) + "-" + std::to_string(i) + "-" +
                   std::to_string(service::now_ms());
    m.client = "laof-demo:" + std::to_string(getpid());
    m.spec_text = jobs::spec_text(spec);
    if (interrupted()) throw std::runtime_error("interrupted");
    // A coordinator that is up acknowledges within milliseconds; a minute means it is not.
    ids.push_back(
        s.submit_and_wait_ack(m, std::min<std::chrono::milliseconds>(deadline, 60s)).job_id);
  }
  const auto end = std::chrono::steady_clock::now() + deadline;
  std::vector<JobOutcome> out(specs.size());
  std::map<std::string, std::string> last;
  for (;;) {
    if (interrupted()) throw std::runtime_error("interrupted");
    s.poll();
    bool all = true;
    for (size_t i = 0; i < specs.size(); ++i) {
      const service::JobStatusMsg* st = &s.jobs().at(ids[i]);
      JobOutcome& o = out[i];
      o.job_id = st->job_id;
      o.name = specs[i].name();
      o.state = to_string(st->state);
      o.message = st->message;
      char line[320];
      std::snprintf(line, sizeof line, "  %-24s %-9s %-10s %6lld/%-6lld loss %.4f  %6.1f samples/s",
                    o.name.c_str(), o.state.c_str(), st->stage.c_str(),
                    static_cast<long long>(st->step), static_cast<long long>(st->total),
                    static_cast<double>(st->loss), st->samples_per_s);
      const std::string key = o.state + st->stage + std::to_string(st->step / 100);
      if (progress && last[o.name] != key) {
        progress(line + (st->message.empty() || st->state == service::JobState::kRunning
                             ? std::string()
                             : "  " + st->message));
        last[o.name] = key;
      }
      if (!service::terminal(st->state)) {
        all = false;
      } else if (st->state == service::JobState::kDone) {
        auto r = s.results().find(st->job_id);
        if (r == s.results().end())
          all = false;  // the result sample follows the status
        else
          o.result = r->second;
      }
    }
    if (all) return out;
    if (std::chrono::steady_clock::now() > end)
      throw std::runtime_error("jobs did not finish within " + std::to_string(deadline.count()) +
                               " s");
    std::this_thread::sleep_for(200ms);
  }
}

}  // namespace laof::cli
