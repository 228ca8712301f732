// LZFSE / LZVN codec: public test vectors (../shared/testdata/lzfse), round trips of every
// encoding, and hardening (truncations and byte flips must throw Error or decode, never crash).
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "engine/core/error.h"
#include "engine/scan/lzfse.h"
#include "tests/unit/engine/scan/sha256.h"

namespace okrobot::scan {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

fs::path vectorDir() { return fs::path(OKROBOT_SHARED_DIR) / "testdata" / "lzfse"; }

Bytes readFile(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

#define REQUIRE_VECTORS()                                                                   \
  if (!fs::is_directory(vectorDir())) {                                                    \
    GTEST_SKIP() << "LZFSE test vectors not found at " << vectorDir() << " (shared folder absent)"; \
  }

// Tiny flat parser for manifest.json: objects of {"file": ..., "sha256": ..., "bytes": N}.
struct ManifestEntry {
  std::string file;
  std::string sha256;
  std::size_t bytes = 0;
};

std::vector<ManifestEntry> readManifest() {
  const Bytes raw = readFile(vectorDir() / "manifest.json");
  const std::string text(raw.begin(), raw.end());
  std::vector<ManifestEntry> out;
  auto field = [&](std::size_t from, const std::string& key) -> std::pair<std::string, std::size_t> {
    const std::size_t k = text.find("\"" + key + "\"", from);
    if (k == std::string::npos) return {"", std::string::npos};
    std::size_t v = text.find(':', k) + 1;
    while (text[v] == ' ') ++v;
    if (text[v] == '"') {
      const std::size_t e = text.find('"', v + 1);
      return {text.substr(v + 1, e - v - 1), e};
    }
    std::size_t e = v;
    while (e < text.size() && std::isdigit(static_cast<unsigned char>(text[e]))) ++e;
    return {text.substr(v, e - v), e};
  };
  std::size_t pos = 0;
  for (;;) {
    const std::size_t open = text.find('{', pos);
    if (open == std::string::npos) break;
    const std::size_t close = text.find('}', open);
    ManifestEntry e;
    e.file = field(open, "file").first;
    e.sha256 = field(open, "sha256").first;
    e.bytes = std::stoull(field(open, "bytes").first);
    out.push_back(e);
    pos = close;
  }
  return out;
}

std::string hexDigest(const Bytes& b) { return test::toHex(test::sha256(b)); }

TEST(Sha256, KnownDigests) {
  EXPECT_EQ(hexDigest({}), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  const std::string abc = "abc";
  EXPECT_EQ(hexDigest(Bytes(abc.begin(), abc.end())),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const std::string two = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  EXPECT_EQ(hexDigest(Bytes(two.begin(), two.end())),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(LzfseVectors, ManifestFilesDecodeToTheirDigests) {
  REQUIRE_VECTORS();
  const auto entries = readManifest();
  ASSERT_GE(entries.size(), 50u);
  for (const auto& e : entries) {
    SCOPED_TRACE(e.file);
    const Bytes in = readFile(vectorDir() / e.file);
    ASSERT_FALSE(in.empty());
    Bytes out(e.bytes);
    ASSERT_EQ(lzfseDecode(in, out), e.bytes);
    EXPECT_EQ(hexDigest(out), e.sha256);
    // The vector variant sizes itself and agrees.
    EXPECT_EQ(lzfseDecodeToVector(in, e.bytes), out);
    // One byte too little room is payload_too_large, never an overrun.
    if (e.bytes > 0) {
      Bytes small(e.bytes - 1);
      try {
        lzfseDecode(in, small);
        ADD_FAILURE() << "decoded into a too-small buffer";
      } catch (const Error& err) {
        EXPECT_EQ(err.code(), Code::payload_too_large) << err.what();
      }
    }
  }
}

// Folders whose X.lzfse comes with X.hash (raw 32-byte SHA-256 of the output).
std::vector<fs::path> hashedVectors() {
  std::vector<fs::path> out;
  for (const char* dir : {"mutate", "special", "snappy"}) {
    for (const auto& entry : fs::directory_iterator(vectorDir() / dir)) {
      const fs::path p = entry.path();
      if (p.extension() != ".lzfse" || p.filename() == "null.vx2.lzfse") continue;
      out.push_back(p);
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(LzfseVectors, HashedFilesDecodeToTheirDigests) {
  REQUIRE_VECTORS();
  const auto files = hashedVectors();
  ASSERT_GE(files.size(), 10u);
  for (const auto& p : files) {
    SCOPED_TRACE(p.string());
    const Bytes in = readFile(p);
    fs::path hash_path = p;
    hash_path.replace_extension(".hash");
    const Bytes want = readFile(hash_path);
    ASSERT_EQ(want.size(), 32u);
    const Bytes out = lzfseDecodeToVector(in, std::size_t{64} << 20);
    const auto got = test::sha256(out);
    EXPECT_TRUE(std::equal(got.begin(), got.end(), want.begin()));
  }
}

TEST(LzfseVectors, RadarBasePayloadMatchesItsDigest) {
  REQUIRE_VECTORS();
  const Bytes in = readFile(vectorDir() / "radar-base" / "lzfse.test.payload.lzfse");
  const Bytes want = readFile(vectorDir() / "radar-base" / "lzfse.test.sha256.bin");
  ASSERT_EQ(want.size(), 32u);
  const auto got = test::sha256(lzfseDecodeToVector(in, 1 << 20));
  EXPECT_TRUE(std::equal(got.begin(), got.end(), want.begin()));
}

TEST(LzfseVectors, MalformedNullVx2IsRejected) {
  REQUIRE_VECTORS();
  const Bytes in = readFile(vectorDir() / "special" / "null.vx2.lzfse");
  Bytes out(1 << 20);
  try {
    lzfseDecode(in, out);
    FAIL() << "null.vx2.lzfse decoded";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::corrupt_input);
    EXPECT_NE(std::string(e.what()).find("at byte offset"), std::string::npos) << e.what();
  }
}

TEST(LzfseVectors, BareLzvnStream) {
  REQUIRE_VECTORS();
  const Bytes in = readFile(vectorDir() / "blacktop" / "lzvn_enc.bin");
  const Bytes want = readFile(vectorDir() / "blacktop" / "lzvn_dec.bin");
  Bytes out(want.size() + 100);
  const std::size_t n = lzvnDecode(in, out);
  out.resize(n);
  EXPECT_EQ(out, want);
  Bytes small(want.size() - 1);
  EXPECT_THROW(lzvnDecode(in, small), Error);
}

TEST(LzfseVectors, BlacktopStreamMatchesDecodedFile) {
  REQUIRE_VECTORS();
  const Bytes in = readFile(vectorDir() / "blacktop" / "enc.bin");
  const Bytes want = readFile(vectorDir() / "blacktop" / "dec.bin");
  EXPECT_EQ(lzfseDecodeToVector(in, want.size()), want);
}

// ---------------------------------------------------------------------------------------------
// Round trips

std::vector<Bytes> sampleInputs() {
  std::mt19937 rng(42);
  std::vector<Bytes> inputs;
  inputs.push_back({});
  inputs.push_back({0x42});
  inputs.push_back(Bytes(7, 'a'));
  inputs.push_back(Bytes(100000, 0));
  {
    Bytes v(70000);
    for (auto& b : v) b = static_cast<std::uint8_t>(rng());
    inputs.push_back(v);
  }
  {
    Bytes v;
    const char* words[] = {"depth ", "frame ", "pose ", "confidence\n", "lidar ", "x"};
    while (v.size() < 300000) {
      for (const char* c = words[rng() % 6]; *c; ++c) v.push_back(static_cast<std::uint8_t>(*c));
    }
    inputs.push_back(v);
  }
  {
    // A depth-like float32 image: a tilted plane in metres with sensor noise.
    Bytes v(256 * 192 * 4);
    std::normal_distribution<float> noise(0.0f, 0.002f);
    for (int y = 0; y < 256; ++y) {
      for (int x = 0; x < 192; ++x) {
        const float d = 1.2f + 0.003f * static_cast<float>(x) + 0.001f * static_cast<float>(y) + noise(rng);
        std::memcpy(v.data() + 4 * (y * 192 + x), &d, 4);
      }
    }
    inputs.push_back(v);
  }
  for (int i = 0; i < 30; ++i) {
    Bytes v(rng() % 3000);
    const unsigned alphabet = 1 + rng() % 8;
    for (auto& b : v) b = static_cast<std::uint8_t>(rng() % alphabet);
    inputs.push_back(v);
  }
  {
    // Periods of every small length (exercises overlapping short-distance matches).
    Bytes v;
    for (int period = 1; period < 40; ++period) {
      for (int i = 0; i < 3000; ++i) v.push_back(static_cast<std::uint8_t>(i % period));
    }
    inputs.push_back(v);
  }
  return inputs;
}

void expectRoundTrip(LzfseEncoding encoding) {
  for (const Bytes& in : sampleInputs()) {
    SCOPED_TRACE("size " + std::to_string(in.size()));
    const Bytes packed = lzfseEncode(in, encoding);
    EXPECT_EQ(lzfseDecodeToVector(packed, in.size()), in);
    Bytes out(in.size());
    EXPECT_EQ(lzfseDecode(packed, out), in.size());
    EXPECT_EQ(out, in);
  }
}

TEST(LzfseRoundTrip, Stored) { expectRoundTrip(LzfseEncoding::stored); }
TEST(LzfseRoundTrip, Lzvn) { expectRoundTrip(LzfseEncoding::lzvn); }
TEST(LzfseRoundTrip, Lzfse) { expectRoundTrip(LzfseEncoding::lzfse); }

TEST(LzfseRoundTrip, BlockKindsAreTheOnesAskedFor) {
  const Bytes in(5000, 'z');
  auto magic = [](const Bytes& b) { return std::string(b.begin(), b.begin() + 4); };
  EXPECT_EQ(magic(lzfseEncode(in, LzfseEncoding::stored)), "bvx-");
  EXPECT_EQ(magic(lzfseEncode(in, LzfseEncoding::lzvn)), "bvxn");
  EXPECT_EQ(magic(lzfseEncode(in, LzfseEncoding::lzfse)), "bvx2");
  EXPECT_EQ(magic(lzfseEncode({}, LzfseEncoding::lzfse)), "bvx$");
}

TEST(LzfseRoundTrip, LargeInputsSplitIntoBlocksAndCompress) {
  std::mt19937 rng(7);
  Bytes in(3 << 20);
  for (std::size_t i = 0; i < in.size(); ++i) in[i] = static_cast<std::uint8_t>((i / 1000) % 7 + (rng() % 4 == 0));
  for (auto enc : {LzfseEncoding::stored, LzfseEncoding::lzvn, LzfseEncoding::lzfse}) {
    const Bytes packed = lzfseEncode(in, enc);
    EXPECT_EQ(lzfseDecodeToVector(packed, in.size()), in);
    if (enc != LzfseEncoding::stored) {
      EXPECT_LT(packed.size(), in.size() / 2);
    }
  }
}

TEST(LzfseRoundTrip, IncompressibleDataFallsBackToStoredBlocks) {
  std::mt19937 rng(17);
  Bytes in(200000);
  for (auto& b : in) b = static_cast<std::uint8_t>(rng());
  for (auto enc : {LzfseEncoding::lzvn, LzfseEncoding::lzfse}) {
    const Bytes packed = lzfseEncode(in, enc);
    EXPECT_LE(packed.size(), in.size() + in.size() / 1000 + 64);
    EXPECT_EQ(lzfseDecodeToVector(packed, in.size()), in);
  }
}

TEST(LzfseRoundTrip, MixedBlockKindsInOneStream) {
  // Streams of each kind, end markers dropped, concatenated: one stream of bvx-, bvxn, bvx2.
  std::mt19937 rng(23);
  Bytes whole, stream;
  for (int part = 0; part < 9; ++part) {
    Bytes in(1000 + rng() % 50000);
    for (std::size_t i = 0; i < in.size(); ++i) in[i] = static_cast<std::uint8_t>((i % (3 + part)) * (rng() % 8 == 0));
    Bytes packed = lzfseEncode(in, static_cast<LzfseEncoding>(part % 3));
    packed.resize(packed.size() - 4);
    stream.insert(stream.end(), packed.begin(), packed.end());
    whole.insert(whole.end(), in.begin(), in.end());
  }
  for (char c : std::string("bvx$")) stream.push_back(static_cast<std::uint8_t>(c));
  EXPECT_EQ(lzfseDecodeToVector(stream, whole.size()), whole);
}

TEST(LzfseDecode, ToVectorHonoursItsCap) {
  const Bytes in(10000, 1);
  const Bytes packed = lzfseEncode(in, LzfseEncoding::lzfse);
  try {
    lzfseDecodeToVector(packed, 9999);
    FAIL() << "cap ignored";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::payload_too_large);
  }
}

TEST(LzfseDecode, DecodedSizeIsTheSumOfTheBlocksAndHonoursItsCap) {
  Bytes in(300000);
  for (std::size_t i = 0; i < in.size(); ++i) in[i] = static_cast<std::uint8_t>((i / 7) % 13);
  for (auto enc : {LzfseEncoding::stored, LzfseEncoding::lzvn, LzfseEncoding::lzfse}) {
    const Bytes packed = lzfseEncode(in, enc);
    EXPECT_EQ(lzfseDecodedSize(packed, in.size()), in.size());
    EXPECT_THROW(lzfseDecodedSize(packed, in.size() - 1), Error);
  }
  EXPECT_EQ(lzfseDecodedSize(lzfseEncode({}, LzfseEncoding::lzfse), 0), 0u);
  const Bytes no_end = {'b', 'v', 'x', '-', 1, 0, 0, 0, 'x'};
  EXPECT_THROW(lzfseDecodedSize(no_end, 100), Error);
}

TEST(LzfseDecode, HugeDeclaredSizeIsRefusedWithoutAllocating) {
  // A bvxn block that claims 4 GiB of output from a few bytes.
  Bytes in = {'b', 'v', 'x', 'n', 0xff, 0xff, 0xff, 0xff, 8, 0, 0, 0, 6, 0, 0, 0, 0, 0, 0, 0, 'b', 'v', 'x', '$'};
  EXPECT_THROW(lzfseDecodeToVector(in, std::size_t{1} << 30), Error);
  Bytes out(64);
  EXPECT_THROW(lzfseDecode(in, out), Error);
}

TEST(LzfseDecode, MessagesNameTheProblemAndOffset) {
  const Bytes in = {'b', 'v', 'x', '?', 0, 0, 0, 0};
  Bytes out(16);
  try {
    lzfseDecode(in, out);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::corrupt_input);
    EXPECT_NE(std::string(e.what()).find("unknown block magic at byte offset 0"), std::string::npos) << e.what();
  }
  try {
    lzfseDecode({}, out);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::corrupt_input);
  }
}

TEST(LzfseDecode, MatchBeforeOutputStartIsCorrupt) {
  // bvxn block: sml_d with L=0, M=3, D=1 as the very first opcode (nothing to copy from).
  Bytes in = {'b', 'v', 'x', 'n', 3, 0, 0, 0, 10, 0, 0, 0, 0x00, 0x01, 6, 0, 0, 0, 0, 0, 0, 0, 'b', 'v', 'x', '$'};
  Bytes out(16);
  try {
    lzfseDecode(in, out);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::corrupt_input);
    EXPECT_NE(std::string(e.what()).find("distance"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------------------------------------
// Hardening: every outcome is a decode or an Error, never a crash (this also runs under ASan).

void decodeOrThrow(const Bytes& in, std::size_t cap) {
  Bytes out(cap);
  try {
    const std::size_t n = lzfseDecode(in, out);
    EXPECT_LE(n, cap);
  } catch (const Error& e) {
    EXPECT_TRUE(e.code() == Code::corrupt_input || e.code() == Code::payload_too_large) << e.what();
  }
  try {
    const Bytes v = lzfseDecodeToVector(in, cap);
    EXPECT_LE(v.size(), cap);
  } catch (const Error&) {
  }
}

std::vector<std::pair<std::string, Bytes>> hardeningCorpus() {
  std::vector<std::pair<std::string, Bytes>> corpus;
  std::mt19937 rng(3);
  Bytes text;
  while (text.size() < 20000) text.push_back(static_cast<std::uint8_t>("abcabdabeaaaa"[rng() % 13]));
  corpus.emplace_back("own-stored", lzfseEncode(text, LzfseEncoding::stored));
  corpus.emplace_back("own-lzvn", lzfseEncode(text, LzfseEncoding::lzvn));
  corpus.emplace_back("own-lzfse", lzfseEncode(text, LzfseEncoding::lzfse));
  if (fs::is_directory(vectorDir())) {
    for (const char* f : {"mutate/vx1.lzfse", "mutate/vx2.lzfse", "mutate/vxn.lzfse", "mutate/raw.lzfse",
                          "special/compound.lzfse", "synth/repl03.lzfse", "snappy/Mark.Twain-Tom.Sawyer.txt.lzfse"}) {
      corpus.emplace_back(f, readFile(vectorDir() / f));
    }
  }
  return corpus;
}

TEST(LzfseHardening, EveryPrefixTruncationThrowsOrDecodes) {
  for (const auto& [name, stream] : hardeningCorpus()) {
    SCOPED_TRACE(name);
    Bytes out(1 << 16);
    for (std::size_t n = 0; n < stream.size(); ++n) {
      const Bytes prefix(stream.begin(), stream.begin() + static_cast<std::ptrdiff_t>(n));
      // A prefix always lacks the end-of-stream block, so it must be refused.
      EXPECT_THROW(lzfseDecode(prefix, out), Error) << "prefix " << n;
    }
  }
}

TEST(LzfseHardening, RandomByteFlipsThrowOrDecode) {
  std::mt19937 rng(11);
  for (const auto& [name, stream] : hardeningCorpus()) {
    SCOPED_TRACE(name);
    for (int trial = 0; trial < 600; ++trial) {
      Bytes m = stream;
      const int flips = 1 + static_cast<int>(rng() % 4);
      for (int f = 0; f < flips; ++f) {
        const std::size_t at = rng() % m.size();
        m[at] = static_cast<std::uint8_t>(trial % 3 == 0 ? rng() : m[at] ^ (1u << (rng() % 8)));
      }
      decodeOrThrow(m, 1 << 16);
    }
  }
}

TEST(LzfseHardening, RandomGarbageAfterMagicThrowsOrDecodes) {
  std::mt19937 rng(5);
  const char* magics[] = {"bvx-", "bvx1", "bvx2", "bvxn", "bvx$"};
  for (int trial = 0; trial < 3000; ++trial) {
    Bytes m(static_cast<std::size_t>(4 + rng() % 900));
    for (auto& b : m) b = static_cast<std::uint8_t>(rng());
    std::memcpy(m.data(), magics[trial % 5], 4);
    decodeOrThrow(m, 1 << 14);
  }
  for (int trial = 0; trial < 2000; ++trial) {
    Bytes m(static_cast<std::size_t>(rng() % 300));
    for (auto& b : m) b = static_cast<std::uint8_t>(rng());
    Bytes out(4096);
    try {
      lzvnDecode(m, out);
    } catch (const Error&) {
    }
  }
}

}  // namespace
}  // namespace okrobot::scan
