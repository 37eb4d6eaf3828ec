// Two workers in separate network namespaces joined by a veth pair (198.18.0.1/24 and
// 198.18.0.2/24, the benchmarking range, only inside namespaces this test creates and deletes)
// train one job together with deploy/dds/multihost-peers.xml. Needs root and `ip netns`.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <thread>

#include "cluster.h"
#include "coordinator/journal.h"
#include "io/files.h"
#include "sys/process.h"

namespace laof::service::testing {
namespace {

using namespace std::chrono_literals;

int sh(const std::string& cmd) {
  return std::system(cmd.c_str());
}

struct Namespaces {
  std::string a, b, va, vb;
  bool ok = false;
  Namespaces() {
    const std::string id = std::to_string(getpid() % 100000);
    a = "laofA" + id;
    b = "laofB" + id;
    va = "lva" + id;
    vb = "lvb" + id;
    ok = sh("ip netns add " + a) == 0 && sh("ip netns add " + b) == 0 &&
         sh("ip link add " + va + " type veth peer name " + vb) == 0 &&
         sh("ip link set " + va + " netns " + a) == 0 &&
         sh("ip link set " + vb + " netns " + b) == 0 &&
         sh("ip -n " + a + " addr add 198.18.0.1/24 dev " + va) == 0 &&
         sh("ip -n " + b + " addr add 198.18.0.2/24 dev " + vb) == 0 &&
         sh("ip -n " + a + " link set " + va + " up") == 0 &&
         sh("ip -n " + b + " link set " + vb + " up") == 0 &&
         sh("ip -n " + a + " link set lo up") == 0 && sh("ip -n " + b + " link set lo up") == 0;
  }
  ~Namespaces() {
    sh("ip netns del " + a + " 2>/dev/null");
    sh("ip netns del " + b + " 2>/dev/null");
  }
};

TEST(ClusterNetns, TwoWorkersInSeparateNamespacesTrainOneJob) {
  if (geteuid() != 0 || sh("ip netns list >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "needs root and `ip netns` (iproute2) to create network namespaces";
  Namespaces ns;
  ASSERT_TRUE(ns.ok) << "could not create the namespaces and the veth pair";
  const std::string dir =
      (std::filesystem::temp_directory_path() / ("laof-netns-" + std::to_string(getpid())))
          .string();
  io::make_dirs(dir);
  const std::string cfg = std::string(LAOF_DDS_CONFIG);
  const std::string multi = cfg.substr(0, cfg.rfind('/')) + "/multihost-peers.xml";
  auto in = [&](const std::string& netns, const std::string& dev, std::vector<std::string> cmd) {
    std::vector<std::string> v = {"ip",
                                  "netns",
                                  "exec",
                                  netns,
                                  "env",
                                  "LAOF_DDS_INTERFACE=" + dev,
                                  "LAOF_DDS_PEER1=198.18.0.1",
                                  "LAOF_DDS_PEER2=198.18.0.2"};
    v.insert(v.end(), cmd.begin(), cmd.end());
    for (const char* a : {"--dds-config", multi.c_str(), "--domain", "7", "--partition", "netns"})
      v.push_back(a);
    return v;
  };
  sys::Child coord = sys::Child::spawn(
      in(ns.a, ns.va, {LAOF_COORDINATOR_BIN, "--state", dir + "/state"}), dir + "/coordinator.log");
  sys::Child w1 = sys::Child::spawn(
      in(ns.a, ns.va, {LAOF_WORKER_BIN, "--name", "wa", "--threads", "1"}), dir + "/wa.log");
  sys::Child w2 = sys::Child::spawn(
      in(ns.b, ns.vb, {LAOF_WORKER_BIN, "--name", "wb", "--threads", "1"}), dir + "/wb.log");
  std::this_thread::sleep_for(2s);
  const std::vector<std::string> ov = {"steps=8"};
  sys::Child submit = sys::Child::spawn(
      in(ns.a, ns.va,
         {LAOF_CLIENT_BIN, "submit", std::string(LAOF_TEST_JOBS) + "/tiny.textproto", "steps=8",
          "--wait", "--json", "--timeout", "20"}),
      dir + "/submit.log");
  const int rc = submit.wait(120s);
  const std::string out = io::read_file(dir + "/submit.log");
  EXPECT_EQ(rc, 0) << out << io::read_file(dir + "/coordinator.log");
  EXPECT_EQ(json_field(out, "params_sha256"), reference_sha("tiny.textproto", ov)) << out;
  EXPECT_NE(out.find("\"wa\""), std::string::npos) << out;
  EXPECT_NE(out.find("\"wb\""), std::string::npos) << out;
  for (sys::Child* c : {&w1, &w2, &coord}) c->signal(SIGTERM);
  for (sys::Child* c : {&w1, &w2, &coord}) EXPECT_EQ(c->wait(10s), 0);
  if (!::testing::Test::HasFailure()) std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace laof::service::testing
