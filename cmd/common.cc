#include "cmd/common.h"

#include <cstdio>

namespace hs::cmd {

void AddCommonFlags(CLI::App& app, CommonFlags* flags) {
  app.add_option("--cache", flags->cache,
                 "artifact store directory (default: $HS_CACHE, else ./cache)");
  app.add_option("--map-size", flags->map_size_gib,
                 "store map size in GiB, a sparse upper bound (default 64)")
      ->check(CLI::Range(0.001, 16384.0));
  app.add_flag_callback("-v,--verbose", [flags] { flags->verbosity = 2; }, "debug logging");
  app.add_flag_callback("-q,--quiet", [flags] { flags->verbosity = 0; }, "warnings only");
}

int ExitCodeFor(const Status& status) {
  if (status.ok()) return 0;
  if (status.code() == StatusCode::kInvalidArgument) return 2;
  return 1;
}

int Report(const std::string& program, const Status& status) {
  if (status.ok()) return 0;
  std::fprintf(stderr, "%s: error: %s\n", program.c_str(), status.message().c_str());
  return ExitCodeFor(status);
}

}  // namespace hs::cmd
