#include "log.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "mcvio/core/error.hpp"

namespace mcvio::app {

void setupLogging(const std::string& level) {
  auto logger = spdlog::stderr_color_mt("mcvio");
  logger->set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
  spdlog::set_default_logger(logger);
  const auto lvl = spdlog::level::from_str(level);
  if (lvl == spdlog::level::off && level != "off")
    throw Error("--log-level", "unknown level '" + level + "' (trace, debug, info, warn, error, off)");
  spdlog::set_level(lvl);
}

}  // namespace mcvio::app
