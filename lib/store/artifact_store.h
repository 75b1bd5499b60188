// The typed artifact store: protobuf messages in LMDB, each inside a checked Envelope.
//
// Writing wraps a message in an Envelope (schema name, format version, payload length, XXH3-64
// checksum). Reading checks all four before the caller sees anything: a value whose checksum,
// schema or length is wrong is Corruption naming the key, never handed back; a value whose
// envelope is of a newer format than kEnvelopeVersion is FailedPrecondition naming the key and
// saying the store is newer than this build (it is not damaged, and nothing overwrites it). Keys are
// "<stage>/<32 hex>/<item>" (see stage_key.h). Thread-safety: as Environment; the store object
// may be shared by threads, each using its own transactions.
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include <google/protobuf/message.h>

#include "lib/core/status.h"
#include "lib/store/lmdb_env.h"

namespace hs {

// Version of the envelope layout itself (not of any payload schema).
inline constexpr uint32_t kEnvelopeVersion = 1;

// Serializes `message` inside an Envelope.
StatusOr<std::string> EncodeEnvelope(const google::protobuf::Message& message);

// Checks the envelope in `bytes` and parses its payload into *message, whose type must be the
// envelope's schema. `key` names the value in errors.
Status DecodeEnvelope(std::string_view bytes, std::string_view key,
                      google::protobuf::Message* message);

// Checks an envelope without knowing its type: structure, length and checksum, and, when the
// schema is one this binary knows, that the payload parses. Sets *schema when not null.
Status VerifyEnvelope(std::string_view bytes, std::string_view key, std::string* schema);

// Parses the payload of a verified envelope into a new message of the schema it names, if this
// binary knows it (for showing values).
StatusOr<std::unique_ptr<google::protobuf::Message>> DecodeAnyEnvelope(std::string_view bytes,
                                                                       std::string_view key);

Status PutMessage(Transaction& txn, std::string_view key, const google::protobuf::Message& m);
// NotFound when the key is absent; Corruption when its value fails the checks.
Status GetMessage(Transaction& txn, std::string_view key, google::protobuf::Message* m);

// The store of one process: an Environment plus the conveniences every stage needs.
class ArtifactStore {
 public:
  static StatusOr<std::unique_ptr<ArtifactStore>> Open(const std::string& dir,
                                                        const EnvironmentOptions& options = {});
  Environment& env() { return *env_; }
  const std::string& dir() const { return env_->dir(); }

  // One-shot reads and writes, each in its own transaction.
  Status Put(std::string_view key, const google::protobuf::Message& m);
  Status Get(std::string_view key, google::protobuf::Message* m);
  StatusOr<bool> Contains(std::string_view key);

 private:
  explicit ArtifactStore(std::unique_ptr<Environment> env) : env_(std::move(env)) {}
  std::unique_ptr<Environment> env_;
};

// The store directory a command should use: --cache if given, else $HS_CACHE, else ./cache.
std::string ResolveCacheDir(const std::string& flag_value);

}  // namespace hs
