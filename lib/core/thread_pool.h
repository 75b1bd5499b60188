// Per-frame parallelism: a fixed set of worker threads pulling indices from a shared counter.
//
// Work is split by index, never by thread, so a result computed for index i is the same
// whatever the thread count (pair it with FrameRng for randomness). Thread-safety: ParallelFor
// may be called from any thread; `fn` runs concurrently on up to `threads` threads and must be
// safe to call so.
#pragma once

#include <cstdint>
#include <functional>

#include "lib/core/status.h"

namespace hs {

// The thread count a config's `threads` means: 0 = one per core (at least 1).
int ResolveThreads(int threads);

// Calls fn(i) for every i in [0, n) on ResolveThreads(threads) threads. Stops handing out new
// indices after the first error and returns the error of the lowest failing index seen.
Status ParallelFor(int64_t n, int threads, const std::function<Status(int64_t)>& fn);

}  // namespace hs
