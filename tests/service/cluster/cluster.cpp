#include "cluster.h"

#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <functional>
#include <thread>

#include "coordinator/journal.h"
#include "io/files.h"
#include "io/sha256.h"
#include "jobs/job_spec.h"

namespace laof::service::testing {

std::string jobs_file(const std::string& file) {
  return std::string(LAOF_TEST_JOBS) + "/" + file;
}

proto::JobSpec load_job(const std::string& file, const std::vector<std::string>& overrides) {
  proto::JobSpec spec = jobs::parse_spec(io::read_file(jobs_file(file)));
  jobs::apply_overrides(spec, overrides);
  return spec;
}

std::function<bool(const JobStatusMsg&)> at_least(int64_t n) {
  return [n](const JobStatusMsg& s) {
    return (s.state == JobState::kRunning && s.step >= n) || s.state == JobState::kDone ||
           s.state == JobState::kFailed;
  };
}

Cluster::Cluster() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string name = std::string(info->test_suite_name()) + "." + info->name();
  domain_ = 120 + static_cast<int>(std::hash<std::string>{}(name) % 100);
  ns_ = "t" + std::to_string(getpid()) + "-" + info->name();
  if (ns_.size() > 60) ns_.resize(60);
  dir_ = (std::filesystem::temp_directory_path() / ("laof-" + ns_)).string();
  std::filesystem::remove_all(dir_);
  io::make_dirs(dir_);
}

Cluster::~Cluster() {
  session_.reset();
  for (auto& [n, w] : workers_) w.signal(SIGKILL);
  coordinator_.signal(SIGKILL);
  workers_.clear();
  coordinator_ = sys::Child();
  if (!::testing::Test::HasFailure())
    std::filesystem::remove_all(dir_);
  else
    std::printf("cluster logs kept in %s\n", dir_.c_str());
}

std::vector<std::string> Cluster::dds_args() const {
  return {"--dds-config", LAOF_DDS_CONFIG, "--domain", std::to_string(domain_), "--partition", ns_};
}

void Cluster::start_coordinator(const std::vector<std::string>& extra,
                                const std::vector<std::string>& env) {
  std::vector<std::string> argv = {LAOF_COORDINATOR_BIN, "--state", dir_ + "/state"};
  for (const auto& a : dds_args()) argv.push_back(a);
  for (const auto& a : extra) argv.push_back(a);
  ++coordinator_starts_;
  coordinator_ = sys::Child::spawn(argv, dir_ + "/coordinator.log", env);
}

void Cluster::start_worker(const std::string& name, int threads,
                           const std::vector<std::string>& env,
                           const std::vector<std::string>& extra) {
  std::vector<std::string> argv = {LAOF_WORKER_BIN, "--name", name, "--threads",
                                   std::to_string(threads)};
  for (const auto& a : dds_args()) argv.push_back(a);
  for (const auto& a : extra) argv.push_back(a);
  workers_[name] = sys::Child::spawn(argv, dir_ + "/" + name + ".log", env);
}

CliResult Cluster::cli(const std::vector<std::string>& args, std::chrono::seconds timeout) {
  static int n = 0;
  const std::string out = dir_ + "/cli-" + std::to_string(++n) + ".log";
  std::vector<std::string> argv = {LAOF_CLIENT_BIN};
  for (const auto& a : args) argv.push_back(a);
  for (const auto& a : dds_args()) argv.push_back(a);
  sys::Child c = sys::Child::spawn(argv, out);
  CliResult r;
  r.rc = c.wait(timeout);
  r.out = io::read_file(out);
  return r;
}

std::string Cluster::submit(const std::string& file, const std::vector<std::string>& overrides) {
  std::vector<std::string> args = {"submit", std::string(LAOF_TEST_JOBS) + "/" + file};
  for (const auto& o : overrides) args.push_back(o);
  args.push_back("--json");
  const CliResult r = cli(args);
  EXPECT_EQ(r.rc, 0) << r.out;
  const std::string job = json_field(r.out, "job");
  EXPECT_FALSE(job.empty()) << r.out;
  return job;
}

ClientSession& Cluster::session() {
  if (!session_) {
    ServiceArgs a;
    a.dds.config_file = LAOF_DDS_CONFIG;
    a.dds.domain = domain_;
    a.ns = ns_;
    session_ = std::make_unique<ClientSession>(a);
  }
  return *session_;
}

JobStatusMsg Cluster::wait_job(const std::string& job,
                               const std::function<bool(const JobStatusMsg&)>& pred,
                               std::chrono::seconds deadline) {
  const auto end = std::chrono::steady_clock::now() + deadline;
  JobStatusMsg last;
  while (std::chrono::steady_clock::now() < end) {
    session().poll();
    auto it = session().jobs().find(job);
    if (it != session().jobs().end()) {
      last = it->second;
      if (pred(last)) return last;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ADD_FAILURE() << "job " << job << " did not reach the expected state in " << deadline.count()
                << " s; last: " << last.state << " step " << last.step << " " << last.message;
  return last;
}

JobStatusMsg Cluster::wait_done(const std::string& job, std::chrono::seconds deadline) {
  return wait_job(
      job,
      [](const JobStatusMsg& s) {
        return s.state == JobState::kDone || s.state == JobState::kFailed ||
               s.state == JobState::kCancelled;
      },
      deadline);
}

void Cluster::wait_workers(size_t n, std::chrono::seconds deadline) {
  const auto end = std::chrono::steady_clock::now() + deadline;
  while (std::chrono::steady_clock::now() < end) {
    session().poll();
    if (session().workers().size() >= n) {
      std::this_thread::sleep_for(std::chrono::milliseconds(700));
      return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ADD_FAILURE() << n << " workers did not announce themselves in " << deadline.count() << " s";
}

void Cluster::wait_log(const std::string& name, const std::string& text,
                       std::chrono::seconds deadline) const {
  const auto end = std::chrono::steady_clock::now() + deadline;
  while (std::chrono::steady_clock::now() < end) {
    if (log(name).find(text) != std::string::npos) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ADD_FAILURE() << name << " did not log '" << text << "' in " << deadline.count()
                << " s; its log:\n"
                << log(name);
}

std::string Cluster::result_sha(const std::string& job) {
  const CliResult r = cli({"results", job, "--json"});
  EXPECT_EQ(r.rc, 0) << r.out;
  return json_field(r.out, "params_sha256");
}

std::string Cluster::log(const std::string& name) const {
  try {
    return io::read_file(dir_ + "/" + name + ".log");
  } catch (const std::exception&) {
    return "";
  }
}

}  // namespace laof::service::testing
