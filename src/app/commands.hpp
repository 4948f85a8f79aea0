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
// A number above zero (or at least zero, when zero_allowed), and at most 1e9: no count or
// span of seconds means more, and "inf" or 1e300 seconds would overflow the nanosecond clock.
inline CLI::Validator numberFromZero(bool zero_allowed) {
  return CLI::Validator(
      [zero_allowed](std::string& v) {
        double x = 0;
        const bool number = parsesAsNumber(v, x);
        if (number && x > 1e9) return "must be a finite number up to 1e9, got '" + v + "'";
        const bool ok = number && (x > 0 || (zero_allowed && x == 0));
        return ok ? std::string() : std::string(zero_allowed ? "must be zero or positive" : "must be positive") + ", got '" + v + "'";
      },
      zero_allowed ? ">= 0" : "> 0");
}
inline CLI::Validator positive() { return numberFromZero(false); }
inline CLI::Validator nonNegative() {
  return numberFromZero(true);
}

// `--set KEY=VALUE`, repeatable: a few of the config's keys changed for one run, without a
// copy of the dataset's calibration (mcvio::withSettings checks them as the file's own).
inline void addSetOption(CLI::App* sub, std::vector<std::string>& set) {
  sub->add_option("--set", set,
                  "set a config key for this run, e.g. --set estimator.window_size=12 (repeatable; docs/config.md)")
      ->take_all()
      ->allow_extra_args(false);
}

// --groundtruth FILE for a subcommand that reads a dataset (EurocReaderOptions::groundtruth);
// `purpose` says what the subcommand uses it for, where that is not plain.
inline void addGroundTruthOption(CLI::App* sub, std::string& path, const std::string& purpose = "") {
  sub->add_option(
      "--groundtruth", path,
      "ground truth, EuRoC's state_groundtruth_estimate0 CSV" + purpose + " (default: the dataset's; a bag has none)");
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
