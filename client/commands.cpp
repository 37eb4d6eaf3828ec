#include "commands.h"

#include <cstdio>
#include <stdexcept>

namespace laof::cli {
namespace {
void usage() {
  std::printf(
      "usage: laof <command> [options]\n"
      "  demo                      the embedded demo (see README)\n"
      "  bench nn [--quick]        learning-core benchmark (JSON lines)\n"
      "  dataset generate|info     synthetic datasets in the paper's HDF5 layout\n"
      "  flow extract|eval|show    optical-flow pseudo-labels\n"
      "  train JOB.textproto       run a training job in this process\n"
      "  cca DIR                   CCA of flow representations vs true actions\n"
      "  report sweep X=DIR ...    probe scores of finished runs against a knob (table, plot)\n"
      "  submit|status|watch|workers|cancel|results|logs   talk to a coordinator over DDS\n");
}
}  // namespace

int dispatch(const Args& args) {
  if (args.empty() || args[0] == "-h" || args[0] == "--help") {
    usage();
    return args.empty() ? 2 : 0;
  }
  const std::string& name = args[0];
  const Args rest(args.begin() + 1, args.end());
  if (name == "bench") return cmd_bench(rest);
  if (name == "demo") return cmd_demo(rest);
  if (name == "dataset") return cmd_dataset(rest);
  if (name == "flow") return cmd_flow(rest);
  if (name == "train") return cmd_train(rest);
  if (name == "cca") return cmd_cca(rest);
  if (name == "report") return cmd_report(rest);
  for (const char* svc : {"submit", "status", "watch", "workers", "cancel", "results", "logs"})
    if (name == svc) return cmd_service(name, rest);
  usage();
  throw std::invalid_argument("unknown command '" + name + "'");
}

}  // namespace laof::cli
