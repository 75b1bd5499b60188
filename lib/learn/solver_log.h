// What the C solvers (libsvm, liblinear) print through their print hooks, into our log. They
// print fragments ("." every so many iterations) as well as whole lines; a thread's fragments
// are gathered and logged a line at a time.
// Thread-safety: LogSolverText is reentrant as long as each thread passes its own `line`.
#pragma once

#include <string>
#include <string_view>

namespace hs {

// Appends `text` to `line` and logs every completed line as "<solver>: <line>", at warning level
// when it contains `warn_if` (e.g. an iteration cap), at debug level otherwise.
void LogSolverText(const char* text, std::string* line, std::string_view solver,
                   std::string_view warn_if);

// A double with enough digits to round-trip (%.17g), for messages.
std::string RoundTripNumber(double v);

}  // namespace hs
