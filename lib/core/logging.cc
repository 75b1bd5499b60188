#include "lib/core/logging.h"

#include <unistd.h>

#include <cstdlib>
#include <memory>

#include <spdlog/sinks/ansicolor_sink.h>
#include <spdlog/spdlog.h>

namespace hs {

bool StderrIsTerminal() { return isatty(STDERR_FILENO) == 1; }

bool UseColorOnStderr() {
  const char* no_color = std::getenv("NO_COLOR");
  if (no_color != nullptr && no_color[0] != '\0') return false;
  return StderrIsTerminal();
}

void InitLogging(int verbosity) {
  auto sink = std::make_shared<spdlog::sinks::ansicolor_stderr_sink_mt>(
      UseColorOnStderr() ? spdlog::color_mode::always : spdlog::color_mode::never);
  auto logger = std::make_shared<spdlog::logger>("holiscene", sink);
  logger->set_pattern("%^%L%$ %H:%M:%S %v");
  spdlog::level::level_enum level = spdlog::level::info;
  if (verbosity <= 0) level = spdlog::level::warn;
  if (verbosity == 2) level = spdlog::level::debug;
  if (verbosity >= 3) level = spdlog::level::trace;
  logger->set_level(level);
  logger->flush_on(spdlog::level::warn);
  spdlog::set_default_logger(std::move(logger));
}

}  // namespace hs
