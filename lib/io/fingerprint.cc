#include "lib/io/fingerprint.h"

#include <filesystem>
#include <fstream>

#include <fmt/format.h>

#include "lib/core/proto_text.h"

namespace hs {
namespace fs = std::filesystem;

StatusOr<Hash128> FingerprintFiles(const std::vector<std::string>& paths) {
  Hasher h;
  h.AddString("holiscene-files-v1");
  h.AddU64(paths.size());
  for (const std::string& path : paths) {
    std::error_code ec;
    const uint64_t size = fs::file_size(path, ec);
    if (ec) return Status::NotFound(fmt::format("{}: {}", path, ec.message()));
    h.AddString(fs::path(path).filename().string());
    h.AddU64(size);
    if (size <= kFullHashBytes) {
      std::string bytes;
      HS_RETURN_IF_ERROR(ReadFileToString(path, &bytes));
      const Hash128 content = HashBytes128(bytes);
      h.AddU64(content.high).AddU64(content.low);
      continue;
    }
    std::ifstream in(path, std::ios::binary);
    if (!in) return Status::IOError(fmt::format("{}: cannot open", path));
    constexpr uint64_t kEdge = 1 << 20, kBlock = 64 << 10, kBlocks = 256;
    std::string buf;
    auto sample = [&](uint64_t offset, uint64_t length) -> Status {
      buf.resize(length);
      in.seekg(static_cast<std::streamoff>(offset));
      if (!in.read(buf.data(), static_cast<std::streamsize>(length)))
        return Status::IOError(fmt::format("{}: read failed at byte {}", path, offset));
      h.AddRaw(buf.data(), buf.size());
      return Status::OK();
    };
    HS_RETURN_IF_ERROR(sample(0, kEdge));
    for (uint64_t b = 0; b < kBlocks; ++b)
      HS_RETURN_IF_ERROR(sample(kEdge + (size - 2 * kEdge - kBlock) * b / (kBlocks - 1), kBlock));
    HS_RETURN_IF_ERROR(sample(size - kEdge, kEdge));
  }
  return h.Finish();
}

}  // namespace hs
