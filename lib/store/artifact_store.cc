#include "lib/store/artifact_store.h"

#include <cstdlib>

#include <fmt/format.h>
#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>
#include <google/protobuf/descriptor.h>
#include <google/protobuf/dynamic_message.h>

#include "lib/core/hash.h"
#include "schemas/store.pb.h"

namespace hs {
namespace {

namespace pb = google::protobuf;

uint64_t EnvelopeChecksum(std::string_view schema, uint32_t version, std::string_view payload) {
  const std::string version_text = std::to_string(version);
  return HashParts64({schema, version_text, payload});
}

Status ParseEnvelope(std::string_view bytes, std::string_view key, holiscene::Envelope* env) {
  if (!env->ParseFromArray(bytes.data(), static_cast<int>(bytes.size())))
    return Status::Corruption(fmt::format("key '{}': value is not an envelope ({} bytes)", key,
                                          bytes.size()));
  // Newer first: a later layout may checksum differently, so nothing else can be checked.
  if (env->format_version() > kEnvelopeVersion)
    return Status::FailedPrecondition(fmt::format(
        "key '{}': written by a newer holiscene (envelope format version {}, this build reads "
        "up to {}): use a newer build with this store", key, env->format_version(),
        kEnvelopeVersion));
  if (env->format_version() != kEnvelopeVersion)
    return Status::Corruption(fmt::format("key '{}': envelope version {} (this build reads {})",
                                          key, env->format_version(), kEnvelopeVersion));
  if (env->payload().size() != env->payload_length())
    return Status::Corruption(fmt::format("key '{}': payload is {} bytes, envelope says {}", key,
                                          env->payload().size(), env->payload_length()));
  if (EnvelopeChecksum(env->schema(), env->format_version(), env->payload()) != env->checksum())
    return Status::Corruption(fmt::format("key '{}': checksum mismatch", key));
  return Status::OK();
}

}  // namespace

StatusOr<std::string> EncodeEnvelope(const pb::Message& message) {
  holiscene::Envelope env;
  env.set_schema(message.GetDescriptor()->full_name());
  env.set_format_version(kEnvelopeVersion);
  {
    // Deterministic: map fields in key order, so a value is a function of its message alone
    // (byte-equal artifacts across runs, thread counts and machines). Messages without maps
    // serialise as they always did.
    pb::io::StringOutputStream stream(env.mutable_payload());
    pb::io::CodedOutputStream coded(&stream);
    coded.SetSerializationDeterministic(true);
    if (!message.SerializeToCodedStream(&coded))
      return Status::Internal(fmt::format("cannot serialize {}", env.schema()));
  }
  env.set_payload_length(env.payload().size());
  env.set_checksum(EnvelopeChecksum(env.schema(), env.format_version(), env.payload()));
  std::string out;
  env.SerializeToString(&out);
  return out;
}

Status DecodeEnvelope(std::string_view bytes, std::string_view key, pb::Message* message) {
  holiscene::Envelope env;
  HS_RETURN_IF_ERROR(ParseEnvelope(bytes, key, &env));
  const std::string& want = message->GetDescriptor()->full_name();
  if (env.schema() != want)
    return Status::Corruption(
        fmt::format("key '{}': holds {} where {} was expected", key, env.schema(), want));
  if (!message->ParseFromString(env.payload()))
    return Status::Corruption(fmt::format("key '{}': payload does not parse as {}", key, want));
  return Status::OK();
}

StatusOr<std::unique_ptr<pb::Message>> DecodeAnyEnvelope(std::string_view bytes,
                                                         std::string_view key) {
  holiscene::Envelope env;
  HS_RETURN_IF_ERROR(ParseEnvelope(bytes, key, &env));
  const pb::Descriptor* d = pb::DescriptorPool::generated_pool()->FindMessageTypeByName(env.schema());
  if (d == nullptr)
    return Status::NotFound(
        fmt::format("key '{}': schema {} is not known to this build", key, env.schema()));
  const pb::Message* prototype = pb::MessageFactory::generated_factory()->GetPrototype(d);
  std::unique_ptr<pb::Message> m(prototype->New());
  if (!m->ParseFromString(env.payload()))
    return Status::Corruption(
        fmt::format("key '{}': payload does not parse as {}", key, env.schema()));
  return m;
}

Status VerifyEnvelope(std::string_view bytes, std::string_view key, std::string* schema) {
  holiscene::Envelope env;
  HS_RETURN_IF_ERROR(ParseEnvelope(bytes, key, &env));
  if (schema != nullptr) *schema = env.schema();
  auto decoded = DecodeAnyEnvelope(bytes, key);
  if (!decoded.ok() && !decoded.status().IsNotFound()) return decoded.status();
  return Status::OK();
}

Status PutMessage(Transaction& txn, std::string_view key, const pb::Message& m) {
  HS_ASSIGN_OR_RETURN(std::string bytes, EncodeEnvelope(m));
  return txn.Put(key, bytes);
}

Status GetMessage(Transaction& txn, std::string_view key, pb::Message* m) {
  std::string_view bytes;
  HS_RETURN_IF_ERROR(txn.Get(key, &bytes));
  return DecodeEnvelope(bytes, key, m).WithContext(txn.store_dir());
}

StatusOr<std::unique_ptr<ArtifactStore>> ArtifactStore::Open(const std::string& dir,
                                                               const EnvironmentOptions& options) {
  HS_ASSIGN_OR_RETURN(auto env, Environment::Open(dir, options));
  return std::unique_ptr<ArtifactStore>(new ArtifactStore(std::move(env)));
}

Status ArtifactStore::Put(std::string_view key, const pb::Message& m) {
  HS_ASSIGN_OR_RETURN(auto txn, env_->BeginWrite());
  HS_RETURN_IF_ERROR(PutMessage(*txn, key, m));
  return txn->Commit();
}

Status ArtifactStore::Get(std::string_view key, pb::Message* m) {
  HS_ASSIGN_OR_RETURN(auto txn, env_->BeginRead());
  return GetMessage(*txn, key, m);
}

StatusOr<bool> ArtifactStore::Contains(std::string_view key) {
  HS_ASSIGN_OR_RETURN(auto txn, env_->BeginRead());
  std::string_view bytes;
  const Status s = txn->Get(key, &bytes);
  if (s.IsNotFound()) return false;
  HS_RETURN_IF_ERROR(s);
  return true;
}

std::string ResolveCacheDir(const std::string& flag_value) {
  if (!flag_value.empty()) return flag_value;
  const char* env = std::getenv("HS_CACHE");
  if (env != nullptr && env[0] != '\0') return env;
  return "cache";
}

}  // namespace hs
