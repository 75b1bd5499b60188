// See solver_log.h.
#include "lib/learn/solver_log.h"

#include <cstdio>

#include <spdlog/spdlog.h>

namespace hs {

void LogSolverText(const char* text, std::string* line, std::string_view solver,
                   std::string_view warn_if) {
  for (const char* p = text; *p != '\0'; ++p) {
    if (*p != '\n') {
      line->push_back(*p);
      continue;
    }
    if (!line->empty()) {
      if (line->find(warn_if) != std::string::npos) spdlog::warn("{}: {}", solver, *line);
      else spdlog::debug("{}: {}", solver, *line);
    }
    line->clear();
  }
}

std::string RoundTripNumber(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

}  // namespace hs
