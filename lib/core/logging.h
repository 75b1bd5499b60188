// Logging: one spdlog logger for the whole process, writing to stderr.
//
// Every library logs through spdlog's default logger (spdlog::info, spdlog::warn, ...), and the
// C libraries we wrap (libsvm, matio, LMDB) are routed into it by their adapters. InitLogging is
// called once by each executable's main; tests may skip it (spdlog's default then applies).
// Thread-safety: spdlog's default logger is thread-safe; InitLogging itself is not.
#pragma once

namespace hs {

// 0 = warnings and errors, 1 = info (default), 2 = debug, 3+ = trace.
void InitLogging(int verbosity);

// True when ANSI colour should be used on stderr: a terminal, and NO_COLOR unset or empty.
bool UseColorOnStderr();

// True when stderr is a terminal.
bool StderrIsTerminal();

}  // namespace hs
