// What every executable shares: the --cache / --verbose flags and turning a Status into one
// line on stderr and an exit code. Only cmd/ exits; libraries return Status.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "lib/core/status.h"

namespace hs::cmd {

struct CommonFlags {
  std::string cache;       // --cache DIR; empty = $HS_CACHE or ./cache
  int verbosity = 1;       // -v / -q
  double map_size_gib = 64;
};

// Adds --cache, --map-size, -v/--verbose and -q/--quiet to `app`.
void AddCommonFlags(CLI::App& app, CommonFlags* flags);

// Prints "PROGRAM: error: MESSAGE" and returns the exit code for the status (0 when OK).
int Report(const std::string& program, const Status& status);

// Exit codes: 0 success, 1 failure of the work, 2 bad usage or config.
int ExitCodeFor(const Status& status);

}  // namespace hs::cmd
