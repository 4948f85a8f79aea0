#pragma once
// Each subcommand of `mcvio` registers its options on the CLI11 app and a function that runs
// it; main() parses, sets up logging, then runs the one subcommand that was given.
#include <CLI/CLI.hpp>

#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

namespace mcvio::app {

struct Command {
  CLI::App* cli = nullptr;
  std::function<int()> run;  ///< exit status
};
using Commands = std::vector<Command>;

// Range checks for numeric options, so that a mistyped value is an error naming the option
// rather than a default silently taken or a garbage figure (a negative --warmup, say).
inline bool parsesAsNumber(const std::string& v, double& x) {
  char* end = nullptr;
  x = std::strtod(v.c_str(), &end);
  return !v.empty() && end == v.c_str() + v.size();
}
inline CLI::Validator positive() {
  return CLI::Validator(
      [](std::string& v) {
        double x = 0;
        return parsesAsNumber(v, x) && x > 0 ? std::string() : "must be positive, got '" + v + "'";
      },
      "> 0");
}
inline CLI::Validator nonNegative() {
  return CLI::Validator(
      [](std::string& v) {
        double x = 0;
        return parsesAsNumber(v, x) && x >= 0 ? std::string() : "must be zero or positive, got '" + v + "'";
      },
      ">= 0");
}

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
