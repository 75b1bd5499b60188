// Elapsed wall time for the per-phase timings that stages log (never for results).
// Thread-safety: pure functions.
#pragma once

#include <chrono>

namespace hs {

using SteadyClock = std::chrono::steady_clock;

inline double MsSince(SteadyClock::time_point start) {
  return std::chrono::duration<double, std::milli>(SteadyClock::now() - start).count();
}
inline double SecondsSince(SteadyClock::time_point start) { return MsSince(start) / 1000.0; }

}  // namespace hs
