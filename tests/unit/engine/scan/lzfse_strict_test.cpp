// LZFSE streams against a strict, independent checker (lzfse_strict_check.h): every output of our
// encoder must pass it; hand-made bvx2 streams with the distances Apple's decoder refuses must be
// refused by our decoder and by the checker, and their valid twins accepted by both.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "engine/core/error.h"
#include "engine/scan/lzfse.h"
#include "tests/unit/engine/scan/lzfse_strict_check.h"

namespace okrobot::scan {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

// ---------------------------------------------------------------------------------------------
// A test-side bvx2 block writer for hand-made streams: explicit literals and (L, M, coded D)
// triples, FSE-coded by walking the checker's decoding tables backwards.

struct RawTriple {
  int l;
  int m;
  int coded_d;  // as sent: 0 repeats the block's previous distance
};

// Frequencies for the symbols in `used` (each at least once), summing to n.
std::vector<int> spreadFreq(const std::vector<int>& used_symbols, int nsymbols, int n) {
  std::vector<int> freq(static_cast<std::size_t>(nsymbols), 0);
  std::vector<int> distinct;
  for (int s : used_symbols) {
    if (freq[static_cast<std::size_t>(s)] == 0) distinct.push_back(s);
    freq[static_cast<std::size_t>(s)] = 1;
  }
  if (distinct.empty()) distinct.push_back(0);
  std::fill(freq.begin(), freq.end(), 0);
  for (std::size_t i = 0; i < static_cast<std::size_t>(n); ++i)
    ++freq[static_cast<std::size_t>(distinct[i % distinct.size()])];
  return freq;
}

// Chunks of bits in the order the decoder reads them.
struct Chunk {
  int n;
  std::uint32_t v;
};

// Encodes the symbol sequence `symbols` (in decoding order) of one FSE chain: returns the start
// state and, per symbol, the state-bit chunk.
int chainEncode(const std::vector<strict::detail::State>& table, const std::vector<int>& symbols,
                std::vector<Chunk>& chunks) {
  chunks.assign(symbols.size(), {0, 0});
  int next = 0;  // state after the last symbol: any will do
  for (std::size_t i = symbols.size(); i-- > 0;) {
    int found = -1;
    for (std::size_t s = 0; s < table.size(); ++s) {
      const auto& e = table[s];
      if (e.symbol == symbols[i] && next >= e.first && next < e.first + (1 << e.nbits))
        found = static_cast<int>(s);
    }
    if (found < 0) throw std::logic_error("symbol not in table");
    chunks[i] = {table[static_cast<std::size_t>(found)].nbits,
                 static_cast<std::uint32_t>(next - table[static_cast<std::size_t>(found)].first)};
    next = found;
  }
  return next;
}

// Lays chunks (decoding order) out as a backward bit stream; returns the final bit count.
int layOut(const std::vector<Chunk>& chunks, Bytes& out) {
  std::size_t total = 0;
  for (const Chunk& c : chunks) total += static_cast<std::size_t>(c.n);
  const std::size_t nbytes = (total + 7) / 8;
  const std::size_t at = out.size();
  out.resize(at + nbytes, 0);
  std::size_t cursor = total;
  for (const Chunk& c : chunks) {
    cursor -= static_cast<std::size_t>(c.n);
    for (int j = 0; j < c.n; ++j) {
      if ((c.v >> j) & 1) out[at + (cursor + j) / 8] |= static_cast<std::uint8_t>(1 << ((cursor + j) % 8));
    }
  }
  return static_cast<int>(total) - static_cast<int>(8 * nbytes);
}

int symbolOf(int value, const int* base, int nsymbols) {
  int s = 0;
  while (s + 1 < nsymbols && base[s + 1] <= value) ++s;
  return s;
}

void putFreq(int v, std::vector<Chunk>& bits) {  // LSB-first prefix code
  if (v < 2)
    bits.push_back({2, static_cast<std::uint32_t>(v << 1)});
  else if (v < 4)
    bits.push_back({3, static_cast<std::uint32_t>(1 | ((v - 2) << 2))});
  else if (v < 8)
    bits.push_back({5, static_cast<std::uint32_t>(3 | ((v - 4) << 3))});
  else if (v < 24)
    bits.push_back({8, static_cast<std::uint32_t>(7 | ((v - 8) << 4))});
  else
    bits.push_back({14, static_cast<std::uint32_t>(15 | ((v - 24) << 4))});
}

// One bvx2 block (no end marker).
Bytes bvx2Block(const Bytes& literals_in, const std::vector<RawTriple>& triples) {
  namespace sd = strict::detail;
  Bytes literals = literals_in;
  while (literals.size() % 4 != 0 || literals.empty()) literals.push_back(0);
  int d_base[64];
  for (int s = 0; s < 64; ++s) d_base[s] = sd::dBase(s);
  std::vector<int> lsyms, msyms, dsyms, litsyms(literals.begin(), literals.end());
  std::uint32_t n_raw = 0;
  for (const RawTriple& t : triples) {
    lsyms.push_back(symbolOf(t.l, sd::kLBase, 20));
    msyms.push_back(symbolOf(t.m, sd::kMBase, 20));
    dsyms.push_back(symbolOf(t.coded_d, d_base, 64));
    n_raw += static_cast<std::uint32_t>(t.l + t.m);
  }
  const auto lf = spreadFreq(lsyms, 20, 64), mf = spreadFreq(msyms, 20, 64), df = spreadFreq(dsyms, 64, 256),
             litf = spreadFreq(litsyms, 256, 1024);
  const auto lt = sd::buildTable(lf, 64, "L", 0), mt = sd::buildTable(mf, 64, "M", 0),
             dt = sd::buildTable(df, 256, "D", 0), litt = sd::buildTable(litf, 1024, "literal", 0);

  Bytes block(32, 0);
  std::vector<Chunk> fbits;
  for (const auto* f : {&lf, &mf, &df, &litf}) {
    for (int v : *f) putFreq(v, fbits);
  }
  {
    std::uint64_t acc = 0;
    int n = 0;
    for (const Chunk& c : fbits) {
      acc |= static_cast<std::uint64_t>(c.v) << n;
      n += c.n;
      while (n >= 8) {
        block.push_back(static_cast<std::uint8_t>(acc));
        acc >>= 8;
        n -= 8;
      }
    }
    if (n > 0) block.push_back(static_cast<std::uint8_t>(acc));
  }
  const std::size_t header_size = block.size();

  // Literals: four chains, symbol i in chain i % 4.
  std::vector<int> chain_syms[4];
  for (std::size_t i = 0; i < literals.size(); ++i) chain_syms[i % 4].push_back(literals[i]);
  std::vector<Chunk> chain_chunks[4];
  int lit_state[4];
  for (int c = 0; c < 4; ++c) lit_state[c] = chainEncode(litt, chain_syms[c], chain_chunks[c]);
  std::vector<Chunk> lit_bits;
  for (std::size_t i = 0; i < literals.size(); ++i) lit_bits.push_back(chain_chunks[i % 4][i / 4]);
  const std::size_t lit_at = block.size();
  const int literal_bits = layOut(lit_bits, block);
  const std::size_t lit_payload = block.size() - lit_at;

  std::vector<Chunk> lc, mc, dc;
  const int l_state = chainEncode(lt, lsyms, lc), m_state = chainEncode(mt, msyms, mc),
            d_state = chainEncode(dt, dsyms, dc);
  std::vector<Chunk> lmd_bits;
  for (std::size_t i = 0; i < triples.size(); ++i) {
    const RawTriple& t = triples[i];
    lmd_bits.push_back(lc[i]);
    lmd_bits.push_back({sd::kLBits[lsyms[i]], static_cast<std::uint32_t>(t.l - sd::kLBase[lsyms[i]])});
    lmd_bits.push_back(mc[i]);
    lmd_bits.push_back({sd::kMBits[msyms[i]], static_cast<std::uint32_t>(t.m - sd::kMBase[msyms[i]])});
    lmd_bits.push_back(dc[i]);
    lmd_bits.push_back({sd::dBits(dsyms[i]), static_cast<std::uint32_t>(t.coded_d - d_base[dsyms[i]])});
  }
  const std::size_t lmd_at = block.size();
  const int lmd_bits_final = layOut(lmd_bits, block);
  const std::size_t lmd_payload = block.size() - lmd_at;

  auto put = [&](std::size_t at, std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i)
      block[at + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v >> (8 * i));
  };
  put(0, 0x32787662, 4);
  put(4, n_raw, 4);
  put(8,
      literals.size() | (lit_payload << 20) | (static_cast<std::uint64_t>(triples.size()) << 40) |
          (static_cast<std::uint64_t>(literal_bits + 7) << 60),
      8);
  put(16,
      static_cast<std::uint64_t>(lit_state[0]) | (static_cast<std::uint64_t>(lit_state[1]) << 10) |
          (static_cast<std::uint64_t>(lit_state[2]) << 20) |
          (static_cast<std::uint64_t>(lit_state[3]) << 30) | (static_cast<std::uint64_t>(lmd_payload) << 40) |
          (static_cast<std::uint64_t>(lmd_bits_final + 7) << 60),
      8);
  put(24,
      header_size | (static_cast<std::uint64_t>(l_state) << 32) |
          (static_cast<std::uint64_t>(m_state) << 42) | (static_cast<std::uint64_t>(d_state) << 52),
      8);
  return block;
}

Bytes stream(std::initializer_list<Bytes> blocks) {
  Bytes s;
  for (const Bytes& b : blocks) s.insert(s.end(), b.begin(), b.end());
  for (char c : std::string("bvx$")) s.push_back(static_cast<std::uint8_t>(c));
  return s;
}

const Bytes kAbcd = {'a', 'b', 'c', 'd'};

// Decoder and checker must agree: both accept with `expected` output, or both refuse.
void expectAccepted(const Bytes& s, const Bytes& expected) {
  const auto r = strict::checkStream(s, 1 << 20);
  EXPECT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.output, expected);
  Bytes out(expected.size() + 64);
  std::size_t n = 0;
  EXPECT_NO_THROW(n = lzfseDecode(s, out));
  out.resize(n);
  EXPECT_EQ(out, expected);
}

void expectRefused(const Bytes& s, const std::string& checker_says) {
  const auto r = strict::checkStream(s, 1 << 20);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find(checker_says), std::string::npos) << r.error;
  Bytes out(1 << 16);
  try {
    lzfseDecode(s, out);
    ADD_FAILURE() << "our decoder accepted a stream Apple's refuses";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::corrupt_input) << e.what();
    EXPECT_NE(std::string(e.what()).find("distance"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------------------------------------
// Regression vectors: distances the reference decoder refuses (issue 10).

TEST(LzfseDistanceRule, FirstTripleRepeatingNoDistanceIsRefused) {
  expectRefused(stream({bvx2Block(kAbcd, {{4, 0, 0}})}), "no distance yet");
  expectAccepted(stream({bvx2Block(kAbcd, {{4, 0, 1}})}), kAbcd);  // the same with D = 1
}

TEST(LzfseDistanceRule, LiteralOnlyTripleWithDistancePastOutputIsRefused) {
  expectRefused(stream({bvx2Block(kAbcd, {{4, 0, 5}})}), "exceeds");  // 5 > 0 + L
  expectAccepted(stream({bvx2Block(kAbcd, {{4, 0, 4}})}), kAbcd);     // D = output + L is fine
}

TEST(LzfseDistanceRule, MatchDistanceOnePastOutputIsRefused) {
  expectRefused(stream({bvx2Block(kAbcd, {{2, 0, 1}, {2, 3, 5}})}), "exceeds");
  expectAccepted(stream({bvx2Block(kAbcd, {{2, 0, 1}, {2, 3, 4}})}),
                 Bytes({'a', 'b', 'c', 'd', 'a', 'b', 'c'}));
}

TEST(LzfseDistanceRule, EveryBlockStartsWithoutADistance) {
  // Block 2's first triple repeats: block 1's distance does not carry over.
  const Bytes first = bvx2Block(kAbcd, {{4, 4, 4}});
  expectRefused(stream({first, bvx2Block(kAbcd, {{4, 0, 0}})}), "no distance yet");
  // A distance reaching back into block 1 is valid: output so far (8) + L (4) = 12.
  Bytes twice = {'a', 'b', 'c', 'd', 'a', 'b', 'c', 'd', 'a', 'b', 'c', 'd', 'a', 'b'};
  expectAccepted(stream({first, bvx2Block(kAbcd, {{4, 2, 12}})}), twice);
  expectRefused(stream({first, bvx2Block(kAbcd, {{4, 2, 13}})}), "exceeds");
}

// ---------------------------------------------------------------------------------------------
// The checker accepts the reference encoder's streams (so it is not stricter than the format).

fs::path vectorDir() { return fs::path(OKROBOT_SHARED_DIR) / "testdata" / "lzfse"; }

Bytes readFile(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

TEST(LzfseStrictChecker, AcceptsEveryReferenceVectorAndRefusesTheMalformedOne) {
  if (!fs::is_directory(vectorDir()))
    GTEST_SKIP() << "LZFSE test vectors not found at " << vectorDir() << " (shared folder absent)";
  int checked = 0;
  for (const auto& e : fs::recursive_directory_iterator(vectorDir())) {
    if (e.path().extension() != ".lzfse" || e.path().parent_path().filename() == "radar-base") continue;
    const Bytes in = readFile(e.path());
    SCOPED_TRACE(e.path().string());
    const auto r = strict::checkStream(in, 64 << 20);
    if (e.path().filename() == "null.vx2.lzfse") {
      EXPECT_FALSE(r.ok);
      continue;
    }
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.output, lzfseDecodeToVector(in, 64 << 20));
    ++checked;
  }
  EXPECT_GE(checked, 10);
}

// ---------------------------------------------------------------------------------------------
// Every output of our encoder passes the checker and decodes to its input.

// A depth frame like the synthetic renderer's: float32 metres, walls and furniture planes with
// edges, sensor noise, a few holes (0).
Bytes depthFrame(int w, int h, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.004f);
  Bytes v(static_cast<std::size_t>(w) * h * 4);
  const float tilt = 0.002f * static_cast<float>(seed % 5);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      float d = 2.5f + tilt * static_cast<float>(x) - 0.003f * static_cast<float>(y);
      if (x > w / 3 && x < w / 2 && y > h / 2) d = 1.1f + 0.0005f * static_cast<float>(y);  // a table leg
      if (y > 3 * h / 4) d = 0.9f + 0.01f * static_cast<float>(h - y);                      // the floor
      d *= 1.0f + noise(rng);
      if (rng() % 97 == 0) d = 0.0f;
      std::memcpy(v.data() + 4 * (static_cast<std::size_t>(y) * w + x), &d, 4);
    }
  }
  return v;
}

Bytes confidenceMap(int w, int h, std::uint32_t seed) {
  std::mt19937 rng(seed);
  Bytes v(static_cast<std::size_t>(w) * h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      std::uint8_t c = 2;
      if (x < 6 || y > h - 9) c = 1;
      if (rng() % 50 == 0) c = static_cast<std::uint8_t>(rng() % 3);
      v[static_cast<std::size_t>(y) * w + x] = c;
    }
  }
  return v;
}

std::vector<std::pair<std::string, Bytes>> corpus() {
  std::mt19937 rng(10);
  std::vector<std::pair<std::string, Bytes>> c;
  auto random = [&](std::size_t n, unsigned alphabet) {
    Bytes v(n);
    for (auto& b : v) b = static_cast<std::uint8_t>(rng() % alphabet);
    return v;
  };
  c.emplace_back("empty", Bytes{});
  c.emplace_back("1 byte", Bytes{0x5a});
  c.emplace_back("3 bytes", Bytes{1, 2, 3});
  c.emplace_back("zeros 1", Bytes(1, 0));
  c.emplace_back("zeros 100k", Bytes(100000, 0));
  c.emplace_back("zeros 3 MiB", Bytes(3 << 20, 0));
  for (std::uint32_t s = 0; s < 4; ++s)
    c.emplace_back("depth 192x256 #" + std::to_string(s), depthFrame(192, 256, s));
  c.emplace_back("depth 640x480", depthFrame(640, 480, 9));
  for (std::uint32_t s = 0; s < 2; ++s)
    c.emplace_back("confidence #" + std::to_string(s), confidenceMap(192, 256, s));
  {
    Bytes text;
    const char* words[] = {"the ",  "robot ", "picks ", "up ",    "a ",
                           "blue ", "mug\n",  "and ",   "drops ", "it, "};
    while (text.size() < 200000) {
      for (const char* p = words[rng() % 10]; *p; ++p) text.push_back(static_cast<std::uint8_t>(*p));
    }
    c.emplace_back("text", text);
  }
  c.emplace_back("random 70k", random(70000, 256));
  c.emplace_back("random 315", random(315, 256));
  c.emplace_back("random 316", random(316, 256));
  for (std::size_t n : {39999u, 40000u, 40001u, 40004u, 80000u, 160003u}) {
    c.emplace_back("random " + std::to_string(n), random(n, 256));
    c.emplace_back("low-entropy " + std::to_string(n), random(n, 3));
  }
  for (std::size_t n : {(1u << 20) - 1, 1u << 20, (1u << 20) + 1})
    c.emplace_back("lzvn block edge " + std::to_string(n), random(n, 5));
  {
    // Literal runs longer than 315 between matches, and matches longer than 2359.
    Bytes v = random(1000, 256);
    const Bytes r = v;
    v.insert(v.end(), r.begin(), r.end());
    v.insert(v.end(), 5000, 7);
    const Bytes tail = random(700, 256);
    v.insert(v.end(), tail.begin(), tail.end());
    v.insert(v.end(), r.begin(), r.end());
    c.emplace_back("long literals and matches", v);
  }
  {
    // 10000+ short matches in one block: the triple limit ends blocks.
    Bytes v;
    while (v.size() < 120000) {
      const Bytes w = random(3, 256);
      for (int k = 0; k < 2; ++k) v.insert(v.end(), w.begin(), w.end());
      v.insert(v.end(), {1, 2, 3, 4});
    }
    c.emplace_back("many short matches", v);
  }
  for (int i = 0; i < 40; ++i) {
    c.emplace_back("small #" + std::to_string(i), random(rng() % 2000, 1 + rng() % 8));
  }
  return c;
}

TEST(LzfseStrictChecker, EveryEncoderOutputPasses) {
  for (const auto& [name, input] : corpus()) {
    for (auto enc : {LzfseEncoding::lzfse, LzfseEncoding::lzvn, LzfseEncoding::stored}) {
      SCOPED_TRACE(name + " encoding " + std::to_string(static_cast<int>(enc)));
      const Bytes packed = lzfseEncode(input, enc);
      const auto r = strict::checkStream(packed, input.size());
      ASSERT_TRUE(r.ok) << r.error;
      ASSERT_EQ(r.output, input);
    }
  }
}

TEST(LzfseStrictChecker, DepthFramesAreCodedAsLzfseNotStored) {
  // Guards against "passing" by falling back to stored blocks: noisy depth still compresses.
  const Bytes frame = depthFrame(192, 256, 1);
  const Bytes packed = lzfseEncode(frame, LzfseEncoding::lzfse);
  EXPECT_EQ(std::string(packed.begin(), packed.begin() + 4), "bvx2");
  EXPECT_LT(packed.size(), frame.size() * 95 / 100);
}

}  // namespace
}  // namespace okrobot::scan
