#pragma once
// Each subcommand of `mcvio` registers its options on the CLI11 app and a function that runs
// it; main() parses, sets up logging, then runs the one subcommand that was given.
#include <CLI/CLI.hpp>

#include <functional>
#include <vector>

namespace mcvio::app {

struct Command {
  CLI::App* cli = nullptr;
  std::function<int()> run;  ///< exit status
};
using Commands = std::vector<Command>;

void addInfoCommand(CLI::App& app, Commands& commands);
void addConfigCommand(CLI::App& app, Commands& commands);
void addSimulateCommand(CLI::App& app, Commands& commands);
void addBenchCommand(CLI::App& app, Commands& commands);
void addEvalCommand(CLI::App& app, Commands& commands);
void addEvalCloudCommand(CLI::App& app, Commands& commands);
void addRunCommand(CLI::App& app, Commands& commands);
void addReportCommand(CLI::App& app, Commands& commands);
void addInitRateCommand(CLI::App& app, Commands& commands);

}  // namespace mcvio::app
