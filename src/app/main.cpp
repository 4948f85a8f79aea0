// The `mcvio` command: one subcommand per capability.
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "log.hpp"
#include "mcvio/core/error.hpp"

int main(int argc, char** argv) {
  CLI::App app{"mcvio: multi-camera visual-inertial odometry (one IMU, any number of cameras)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "mcvio " MCVIO_VERSION);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off")->capture_default_str();
  mcvio::app::Commands commands;
  mcvio::app::addInfoCommand(app, commands);
  mcvio::app::addConfigCommand(app, commands);
  mcvio::app::addSimulateCommand(app, commands);
  mcvio::app::addRunCommand(app, commands);
  mcvio::app::addReportCommand(app, commands);
  mcvio::app::addInitRateCommand(app, commands);
  mcvio::app::addBenchCommand(app, commands);
  mcvio::app::addEvalCommand(app, commands);
  mcvio::app::addEvalCloudCommand(app, commands);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    mcvio::app::setupLogging(log_level);
    for (const auto& c : commands)
      if (c.cli->parsed()) return c.run();
    return 2;
  } catch (const mcvio::Error& e) {
    spdlog::error("{}", e.what());
    return 1;
  } catch (const std::exception& e) {
    spdlog::error("unexpected error: {}", e.what());
    return 1;
  }
}
