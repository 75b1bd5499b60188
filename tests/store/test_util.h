// Helpers for store tests: temporary directories and running the fixture executables.
#pragma once

#include <string>
#include <vector>

namespace hs::testing_util {

// A fresh empty directory under the test temp dir, removed at destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::string& path() const { return path_; }
  std::string Sub(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

struct ProcessResult {
  int exit_code = -1;  // -signal when killed by a signal
  std::string out;     // stdout
  std::string err;     // stderr
};

// Runs argv[0] with arguments, waits, captures stdout and stderr.
ProcessResult RunProcess(const std::vector<std::string>& argv);

// Starts a process without waiting; returns its pid (stdout/stderr to /dev/null).
int StartProcess(const std::vector<std::string>& argv);

// The stage key the fixture stage prints: "key=<stage>/<hex> computed=..." -> "<stage>/<hex>".
std::string StageKeyFromChildOutput(const std::string& out);

}  // namespace hs::testing_util
