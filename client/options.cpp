#include "options.h"

#include <algorithm>
#include <cstdio>
#include <stdexcept>

#include "envs/tasks.h"

namespace laof::cli {

void subcommand_group(CLI::App& group, Command& run) {
  group.require_subcommand(0, 1);
  // Runs after the chosen subcommand's callback: only sets `run` when none was chosen.
  group.callback([&group, &run] {
    if (!group.get_subcommands().empty()) return;
    run = [&group] {
      std::printf("%s", group.help().c_str());
      return 2;
    };
  });
}

void add_knob_options(CLI::App& app, envs::Knobs& knobs) {
  for (const auto& [name, help] : envs::knob_help()) {
    std::string dashed = name;
    std::replace(dashed.begin(), dashed.end(), '_', '-');
    const std::string names = "--" + dashed + (dashed == name ? "" : ",--" + name);
    app.add_option_function<std::string>(
           names,
           [&knobs, name = name, dashed](const std::string& v) {
             try {
               envs::set_knob(knobs, name, v);
             } catch (const std::invalid_argument& e) {
               throw CLI::ValidationError("--" + dashed, e.what());
             }
           },
           help)
        ->type_name("V")
        ->group("Knobs (envs/knobs.h; defaults per task, see envs/tasks.h)");
  }
}

void hide_required_defaults(CLI::App& app) {
  for (CLI::Option* o : app.get_options())
    if (o->get_required()) o->default_str("");
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; }))
    hide_required_defaults(*sub);
}

CLI::Validator at_least(long long min) {
  return CLI::Validator(
      [min](std::string& v) {
        long long x = 0;
        if (!CLI::detail::lexical_cast(v, x)) return "'" + v + "' is not an integer";
        if (x < min) return v + " is below " + std::to_string(min);
        return std::string();
      },
      ">= " + std::to_string(min));
}

CLI::Validator known_task() {
  std::string names;
  for (const auto& t : envs::all_tasks()) names += (names.empty() ? "" : "|") + t.name;
  return CLI::Validator(
      [](std::string& task) {
        try {
          envs::task_info(task);
          return std::string();
        } catch (const std::invalid_argument& e) {
          return std::string(e.what());
        }
      },
      names, "task");
}

}  // namespace laof::cli
