// Hashing: XXH3-128 for content-derived keys, XXH3-64 for value checksums (libxxhash).
//
// Hasher feeds typed fields with explicit framing (lengths before strings, little-endian
// integers), so two different field sequences cannot produce the same byte stream.
// Thread-safety: Hasher is a value; use one per thread.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <memory>
#include <string>
#include <string_view>

namespace hs {

struct Hash128 {
  uint64_t high = 0;
  uint64_t low = 0;

  // 32 lowercase hex digits, high word first (XXH3's canonical big-endian form).
  std::string ToHex() const;
  static bool FromHex(std::string_view hex, Hash128* out);
  friend bool operator==(const Hash128&, const Hash128&) = default;
};

Hash128 HashBytes128(std::string_view bytes);
uint64_t HashBytes64(std::string_view bytes);

// XXH3-64 over several byte strings, each framed by its length (for checksums of records).
uint64_t HashParts64(std::initializer_list<std::string_view> parts);

class Hasher {
 public:
  Hasher();
  ~Hasher();
  Hasher(const Hasher&) = delete;
  Hasher& operator=(const Hasher&) = delete;

  // A length-prefixed string.
  Hasher& AddString(std::string_view s);
  Hasher& AddU64(uint64_t v);
  Hasher& AddI64(int64_t v) { return AddU64(static_cast<uint64_t>(v)); }
  Hasher& AddRaw(const void* data, size_t size);

  Hash128 Finish() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace hs
