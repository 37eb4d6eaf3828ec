#pragma once
// What the `laof` commands share in declaring their options with CLI11 (client/cmd_*.cpp).
#include <CLI/CLI.hpp>
#include <string>

#include "commands.h"
#include "envs/knobs.h"

namespace laof::cli {

// A command with subcommands (laof dataset, flow, bench, report): one of them may follow; with
// none, `run` prints the group's help and returns 2 (bad usage).
void subcommand_group(CLI::App& group, Command& run);

// --NAME V for every environment knob (envs/knobs.h), e.g. --obs-size (also spelled
// --obs_size, as the knob is); envs::set_knob sets and checks the value, and its error names
// the option.
void add_knob_options(CLI::App& app, envs::Knobs& knobs);

// Drops the shown default of every required option of `app` and its subcommands (a value the
// command line must give has none). Call once all options are declared.
void hide_required_defaults(CLI::App& app);

// Accepts an integer >= min; the error names the value ("--threads: 'abc' is not an integer",
// "--threads: 0 is below 1").
CLI::Validator at_least(long long min);

// Accepts the name of one of the tasks (envs/tasks.h); the error lists them.
CLI::Validator known_task();

}  // namespace laof::cli
