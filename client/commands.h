#pragma once
// The `laof` subcommands. Each client/cmd_<name>.cpp (bench_<name>.cpp for `laof bench <name>`)
// declares its subcommand and options on the CLI11 app (add_<name>); when the command line
// chooses it, its callback sets `run` (a Command) to the command, which main() calls after the
// parse. A command returns the exit code and throws on errors (main prints them).
#include <functional>
#include <string>

namespace CLI {
class App;
}

namespace laof::cli {

using Command = std::function<int()>;

// Every command below, on `laof` (commands.cpp).
void add_commands(CLI::App& laof, Command& run);

void add_bench(CLI::App& laof, Command& run);  // laof bench nn|env|flow|service
void add_bench_env(CLI::App& bench,
                   Command& run);  // laof bench env      (client/bench_env.cpp, issue 3)
void add_bench_flow(CLI::App& bench,
                    Command& run);  // laof bench flow     (client/bench_flow.cpp, issue 4)
void add_bench_service(CLI::App& bench,
                       Command& run);  // laof bench service (client/bench_service.cpp, issue 6)
void add_bench_features(CLI::App& bench,
                        Command& run);  // laof bench features (client/bench_features.cpp, issue 18)
void add_demo(CLI::App& laof, Command& run);      // laof demo
void add_dataset(CLI::App& laof, Command& run);   // laof dataset generate|info|split    (issue 3)
void add_flow(CLI::App& laof, Command& run);      // laof flow extract|eval|show         (issue 4)
void add_train(CLI::App& laof, Command& run);     // laof train JOB.textproto [k=v ...]  (issue 5)
void add_cca(CLI::App& laof, Command& run);       // laof cca DIR                        (issue 5)
void add_report(CLI::App& laof, Command& run);    // laof report sweep X=DIR ...         (issue 19)
void add_features(CLI::App& laof, Command& run);  // laof features make-encoder|extract (issue 18)
// `laof flow show DATASET --out PNG` with its defaults (cmd_flow.cpp; the demo's flow strip).
int flow_strip(const std::string& dataset, const std::string& png);
// DDS client commands (issue 6): submit, status, watch, workers, cancel, results, logs.
void add_service_commands(CLI::App& laof, Command& run);

}  // namespace laof::cli
