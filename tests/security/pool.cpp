#include "pool.h"

#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <mutex>
#include <thread>

#include "coordinator/journal.h"
#include "io/files.h"
#include "io/sha256.h"
#include "jobs/job_spec.h"

namespace laof::security_testing {

using service::JobState;
using sys::Child;

namespace {

std::string pki_dir() {
  static std::once_flag once;
  static std::string dir;
  std::call_once(once, [] {
    dir = (std::filesystem::temp_directory_path() / ("laof-pki-" + std::to_string(getpid())))
              .string();
    std::filesystem::remove_all(dir);
    const std::string cmd = std::string("bash ") + LAOF_MAKE_PKI + " --out " + dir +
                            " --extra-ca rogue --workers w1,w2 --clients alice,bob --base " +
                            LAOF_DDS_CONFIG + " > " + dir + ".log 2>&1";
    if (std::system(cmd.c_str()) != 0) {
      std::printf("make-pki.sh failed:\n%s\n", io::read_file(dir + ".log").c_str());
      std::abort();
    }
    std::atexit([] { std::filesystem::remove_all(dir); });
  });
  return dir;
}

}  // namespace

std::string config(const std::string& role) {
  if (role == "plain") return LAOF_DDS_CONFIG;
  return pki_dir() + "/" + role + ".xml";
}

Pool::Pool(bool secure) : secure_(secure) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string name = std::string(info->test_suite_name()) + "." + info->name();
  // Domains 20-99: the service's cluster tests use 120-219.
  domain_ = 20 + static_cast<int>(std::hash<std::string>{}(name) % 80);
  ns_ = "s" + std::to_string(getpid()) + "-" + info->name();
  if (ns_.size() > 60) ns_.resize(60);
  dir_ = (std::filesystem::temp_directory_path() / ("laof-" + ns_)).string();
  std::filesystem::remove_all(dir_);
  io::make_dirs(dir_);
  if (secure_) pki_dir();
}

Pool::~Pool() {
  session_.reset();
  for (auto& [n, w] : workers_) w.signal(SIGKILL);
  coordinator_.signal(SIGKILL);
  workers_.clear();
  coordinator_ = sys::Child();
  if (!::testing::Test::HasFailure())
    std::filesystem::remove_all(dir_);
  else
    std::printf("pool logs kept in %s\n", dir_.c_str());
}

std::vector<std::string> Pool::dds_args(const std::string& role) const {
  return {"--dds-config", config(secure_ || role == "rogue" ? role : "plain"),
          "--domain",     std::to_string(domain_),
          "--partition",  ns_};
}

void Pool::start_coordinator(const std::vector<std::string>& extra) {
  std::vector<std::string> argv = {LAOF_COORDINATOR_BIN, "--state", dir_ + "/state"};
  coordinator_extra_ = extra;
  for (const auto& a : extra) argv.push_back(a);
  for (const auto& a : dds_args("coordinator")) argv.push_back(a);
  coordinator_ = sys::Child::spawn(argv, dir_ + "/coordinator.log");
}

void Pool::restart_coordinator() {
  coordinator_.signal(SIGKILL);
  coordinator_.wait(std::chrono::seconds(10));
  start_coordinator(coordinator_extra_);
}

void Pool::start_worker(const std::string& name, const std::string& role) {
  std::vector<std::string> argv = {LAOF_WORKER_BIN, "--name", name, "--threads", "2"};
  for (const auto& a : dds_args(role.empty() ? "worker" : role)) argv.push_back(a);
  workers_[name] = sys::Child::spawn(argv, dir_ + "/" + name + ".log");
}

CliRun Pool::cli(const std::vector<std::string>& args, const std::string& role,
                 std::chrono::seconds timeout) {
  const std::string out = dir_ + "/cli-" + std::to_string(++runs_) + ".log";
  std::vector<std::string> argv = {LAOF_CLIENT_BIN};
  for (const auto& a : args) argv.push_back(a);
  for (const auto& a : dds_args(role.empty() ? "client" : role)) argv.push_back(a);
  sys::Child c = sys::Child::spawn(argv, out);
  CliRun r;
  r.rc = c.wait(timeout);
  r.out = io::read_file(out);
  return r;
}

sys::Child Pool::rogue(const std::string& mode, double seconds, const std::string& job,
                       const std::string& role, const std::string& log_name,
                       const std::vector<std::string>& extra) {
  std::vector<std::string> argv = {LAOF_ROGUE_BIN, mode, std::to_string(seconds), job};
  for (const auto& a : extra) argv.push_back(a);
  for (const auto& a : dds_args(role)) argv.push_back(a);
  return sys::Child::spawn(argv, dir_ + "/" + log_name + ".log");
}

std::string Pool::submit(const std::string& file, const std::vector<std::string>& overrides) {
  std::vector<std::string> args = {"submit", std::string(LAOF_TEST_JOBS) + "/" + file};
  for (const auto& o : overrides) args.push_back(o);
  args.push_back("--json");
  const CliRun r = cli(args);
  EXPECT_EQ(r.rc, 0) << r.out;
  const std::string job = json_field(r.out, "job");
  EXPECT_FALSE(job.empty()) << r.out;
  return job;
}

service::ClientSession& Pool::session() {
  if (!session_) {
    service::ServiceArgs a;
    a.dds.config_file = config(secure_ ? "client" : "plain");
    a.dds.domain = domain_;
    a.ns = ns_;
    session_ = std::make_unique<service::ClientSession>(a);
  }
  return *session_;
}

service::JobStatusMsg Pool::wait_done(const std::string& job, std::chrono::seconds deadline) {
  const auto end = std::chrono::steady_clock::now() + deadline;
  service::JobStatusMsg last;
  while (std::chrono::steady_clock::now() < end) {
    session().poll();
    auto it = session().jobs().find(job);
    if (it != session().jobs().end()) {
      last = it->second;
      if (last.state == JobState::kDone || last.state == JobState::kFailed ||
          last.state == JobState::kCancelled)
        return last;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ADD_FAILURE() << "job " << job << " not finished in " << deadline.count()
                << " s; last: " << last.state << " step " << last.step << " " << last.message;
  return last;
}

std::string Pool::result_sha(const std::string& job) {
  const CliRun r = cli({"results", job, "--json"});
  EXPECT_EQ(r.rc, 0) << r.out;
  return json_field(r.out, "params_sha256");
}

bool Pool::wait_workers(size_t n, std::chrono::seconds deadline) {
  const auto end = std::chrono::steady_clock::now() + deadline;
  while (std::chrono::steady_clock::now() < end) {
    session().poll();
    if (session().workers().size() >= n) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

std::string Pool::log(const std::string& name) const {
  try {
    return io::read_file(dir_ + "/" + name + ".log");
  } catch (const std::exception&) {
    return "";
  }
}

bool contains(const std::string& text, const std::string& what) {
  return text.find(what) != std::string::npos;
}

}  // namespace laof::security_testing
