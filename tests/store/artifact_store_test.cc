// Tests for lib/store/artifact_store: envelopes, and corruption caught on read and by verify.
#include <filesystem>
#include <fstream>
#include <iterator>

#include <gtest/gtest.h>

#include "lib/pipeline/cache_admin.h"
#include "lib/store/artifact_store.h"
#include "schemas/store.pb.h"
#include "tests/fixtures/fixture.pb.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

using holiscene::test::FixturePayload;
using testing_util::TempDir;

FixturePayload Payload(const std::string& item, const std::string& data) {
  FixturePayload p;
  p.set_item(item);
  p.set_data(data);
  return p;
}

TEST(ArtifactStoreTest, MessagesRoundTrip) {
  TempDir dir;
  auto store = ArtifactStore::Open(dir.Sub("store"));
  ASSERT_TRUE(store.ok());
  std::string data(300 << 10, '\0');
  for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<char>(i * 31 + 7);
  ASSERT_TRUE((*store)->Put("s/00000000000000000000000000000000/000001", Payload("a", data)).ok());
  FixturePayload back;
  ASSERT_TRUE((*store)->Get("s/00000000000000000000000000000000/000001", &back).ok());
  EXPECT_EQ(back.item(), "a");
  EXPECT_EQ(back.data(), data);
  EXPECT_TRUE((*store)->Get("s/00000000000000000000000000000000/000002", &back).IsNotFound());
  EXPECT_TRUE(*(*store)->Contains("s/00000000000000000000000000000000/000001"));
}

TEST(ArtifactStoreTest, BadEnvelopesAreCorruptionNamingTheKey) {
  auto bytes = EncodeEnvelope(Payload("a", std::string(5000, 'q')));
  ASSERT_TRUE(bytes.ok());
  FixturePayload out;
  ASSERT_TRUE(DecodeEnvelope(*bytes, "k", &out).ok());

  // A flipped byte inside the payload: the checksum catches it.
  std::string flipped = *bytes;
  flipped[flipped.size() - 100] ^= 0x01;
  Status s = DecodeEnvelope(flipped, "stage/x/000001", &out);
  EXPECT_TRUE(s.IsCorruption());
  EXPECT_NE(s.message().find("'stage/x/000001'"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("checksum"), std::string::npos) << s.message();

  // Truncated: not even an envelope, or a payload shorter than recorded.
  s = DecodeEnvelope(std::string_view(*bytes).substr(0, bytes->size() - 10), "k2", &out);
  EXPECT_TRUE(s.IsCorruption()) << s.ToString();
  EXPECT_NE(s.message().find("'k2'"), std::string::npos);

  // The right bytes read as the wrong type.
  holiscene::Manifest manifest;
  s = DecodeEnvelope(*bytes, "k3", &manifest);
  EXPECT_TRUE(s.IsCorruption());
  EXPECT_NE(s.message().find("holiscene.test.FixturePayload"), std::string::npos) << s.message();

  // A payload length that disagrees with the payload.
  holiscene::Envelope env;
  ASSERT_TRUE(env.ParseFromString(*bytes));
  env.set_payload_length(env.payload_length() + 1);
  s = DecodeEnvelope(env.SerializeAsString(), "k4", &out);
  EXPECT_TRUE(s.IsCorruption());
  EXPECT_NE(s.message().find("bytes"), std::string::npos);

  // Garbage.
  EXPECT_TRUE(DecodeEnvelope("\xff\xff\xff", "k5", &out).IsCorruption());
}

// A byte flipped inside data.mdb is reported by a read and by verify, and nothing else breaks.
TEST(ArtifactStoreTest, ByteFlippedOnDiskIsReportedByReadAndVerify) {
  TempDir dir;
  const std::string path = dir.Sub("store");
  const std::string canary(8192, 'Z');  // an overflow page's worth: contiguous in the file
  const std::string bad_key = "fx/0123456789abcdef0123456789abcdef/000002";
  {
    auto store = ArtifactStore::Open(path);
    ASSERT_TRUE(store.ok());
    ASSERT_TRUE((*store)->Put("fx/0123456789abcdef0123456789abcdef/000001",
                              Payload("1", std::string(8192, 'A'))).ok());
    ASSERT_TRUE((*store)->Put(bad_key, Payload("2", canary)).ok());
  }
  {
    std::fstream f(path + "/data.mdb", std::ios::in | std::ios::out | std::ios::binary);
    std::string file((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    const size_t at = file.find(canary);
    ASSERT_NE(at, std::string::npos);
    f.seekp(static_cast<std::streamoff>(at + 4000));
    f.put('Y');
  }
  auto store = ArtifactStore::Open(path);
  ASSERT_TRUE(store.ok());
  FixturePayload out;
  const Status s = (*store)->Get(bad_key, &out);
  EXPECT_TRUE(s.IsCorruption()) << s.ToString();
  EXPECT_NE(s.message().find(bad_key), std::string::npos) << s.message();
  EXPECT_TRUE((*store)->Get("fx/0123456789abcdef0123456789abcdef/000001", &out).ok());

  auto report = VerifyStore(**store);
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->values, 2);
  ASSERT_EQ(report->bad.size(), 1u);
  EXPECT_NE(report->bad[0].find(bad_key), std::string::npos);
  store->reset();

  const auto result = testing_util::RunProcess({HS_CACHE_BIN, "--cache", path, "verify"});
  EXPECT_EQ(result.exit_code, 1) << result.out << result.err;
  EXPECT_NE(result.out.find(bad_key), std::string::npos) << result.out;
}

}  // namespace
}  // namespace hs
