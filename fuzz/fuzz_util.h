// Shared pieces of the libFuzzer targets in fuzz/: a per-process scratch file for the readers
// that take a path (matio and HDF5 read files, not buffers), and the bytes-to-string helper.
//
// The scratch directory is $HS_FUZZ_TMPDIR, else /dev/shm when writable, else $TMPDIR, else /tmp;
// each process (libFuzzer -jobs/-fork workers included) gets its own subdirectory, removed at
// exit. Thread-safety: one fuzz input at a time, as libFuzzer runs them.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace hs::fuzz {

inline std::string_view AsBytes(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

class ScratchDir {
 public:
  explicit ScratchDir(std::string_view target) {
    namespace fs = std::filesystem;
    std::string base;
    if (const char* env = std::getenv("HS_FUZZ_TMPDIR"); env != nullptr && *env != '\0') {
      base = env;
    } else if (access("/dev/shm", W_OK) == 0) {
      base = "/dev/shm";
    } else if (const char* tmp = std::getenv("TMPDIR"); tmp != nullptr && *tmp != '\0') {
      base = tmp;
    } else {
      base = "/tmp";
    }
    dir_ = (fs::path(base) / ("hs-fuzz-" + std::string(target) + "-" + std::to_string(getpid())))
               .string();
    std::error_code ec;
    fs::create_directories(dir_, ec);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;

  const std::string& dir() const { return dir_; }
  std::string Path(std::string_view relative) const { return dir_ + "/" + std::string(relative); }

  // Writes `bytes` to Path(relative), creating parent folders; returns the path.
  std::string Write(std::string_view relative, std::string_view bytes) const {
    const std::string path = Path(relative);
    std::error_code ec;
    std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    return path;
  }

 private:
  std::string dir_;
};

// One scratch directory per target process, destroyed at exit.
inline ScratchDir& Scratch(std::string_view target) {
  static ScratchDir* dir = new ScratchDir(target);
  static const bool registered = [] {
    std::atexit([] { delete dir; });
    return true;
  }();
  (void)registered;
  return *dir;
}

}  // namespace hs::fuzz
