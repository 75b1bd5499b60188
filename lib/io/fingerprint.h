// Content fingerprints of a dataset's source files: what an importer's stage key records for
// its input, so moving a dataset keeps its cache and editing a file invalidates it.
// Thread-safety: pure function.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "lib/core/hash.h"
#include "lib/core/status.h"

namespace hs {

// A fingerprint of the files' names, sizes and contents (XXH3-128), in order. Files up to
// kFullHashBytes are hashed whole; larger ones (a 6 GB NYU .mat) by their size, their first and
// last MiB and 256 evenly spaced 64 KiB blocks, so that computing an importer's key (which every
// later stage does) costs milliseconds, not a pass over the file. An edit that keeps the size
// and touches no sampled block would go unnoticed: re-import with `hs-cache rm dataset/`.
inline constexpr uint64_t kFullHashBytes = uint64_t{256} << 20;
StatusOr<Hash128> FingerprintFiles(const std::vector<std::string>& paths);

}  // namespace hs
