#pragma once
#include <string>

namespace mcvio::app {

/// Sets spdlog's level from trace|debug|info|warn|error|off; messages go to stderr so that
/// stdout stays clean for --json output.
void setupLogging(const std::string& level);

}  // namespace mcvio::app
