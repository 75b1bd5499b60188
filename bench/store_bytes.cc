// hs_bench_store_bytes: exact sizes of a store's stages, for `make bench`'s "store bytes per
// frame" column (hs-cache ls prints the same listing with rounded sizes). One tab-separated line
// per stage key: stage, key hex, per-frame items, bytes (keys + values, the manifest and other
// '@' items included), complete (1/0). Reads the store (never creates one); writes nothing.
#include <cstdio>
#include <string>

#include "lib/pipeline/cache_admin.h"
#include "lib/store/artifact_store.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: hs_bench_store_bytes CACHE_DIR\n");
    return 2;
  }
  hs::EnvironmentOptions options;
  options.create = false;
  auto store = hs::ArtifactStore::Open(argv[1], options);
  if (!store.ok()) {
    std::fprintf(stderr, "hs_bench_store_bytes: %s\n", store.status().ToString().c_str());
    return 1;
  }
  auto listing = hs::ListStages(**store, "");
  if (!listing.ok()) {
    std::fprintf(stderr, "hs_bench_store_bytes: %s\n", listing.status().ToString().c_str());
    return 1;
  }
  for (const hs::StageListing& l : *listing)
    std::printf("%s\t%s\t%lld\t%lld\t%d\n", l.stage.c_str(), l.hex.c_str(),
                static_cast<long long>(l.items), static_cast<long long>(l.bytes),
                l.has_manifest && l.manifest.complete() ? 1 : 0);
  return 0;
}
