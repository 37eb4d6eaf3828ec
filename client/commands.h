#pragma once
// The `laof` subcommands. Each is implemented in its own client/cmd_<name>.cpp, takes the
// arguments after its name, returns the exit code and throws on errors (main prints them).
#include <string>
#include <vector>

namespace laof::cli {

using Args = std::vector<std::string>;

int dispatch(const Args& args);

int cmd_bench(const Args& args);      // laof bench nn|env|flow|service ...
int bench_env(const Args& args);      // laof bench env      (client/bench_env.cpp, issue 3)
int bench_flow(const Args& args);     // laof bench flow     (client/bench_flow.cpp, issue 4)
int bench_service(const Args& args);  // laof bench service (client/bench_service.cpp, issue 6)
int cmd_demo(const Args& args);       // laof demo
int cmd_dataset(const Args& args);    // laof dataset generate|info ...        (issue 3)
int cmd_flow(const Args& args);       // laof flow extract|eval|show ...       (issue 4)
int cmd_train(const Args& args);      // laof train JOB.textproto [k=v ...]    (issue 5)
int cmd_cca(const Args& args);        // laof cca DIR                          (issue 5)
int cmd_report(const Args& args);     // laof report sweep X=DIR ...           (issue 19)
// DDS client commands (issue 6): submit, status, watch, workers, cancel, results, logs.
int cmd_service(const std::string& name, const Args& args);

}  // namespace laof::cli
