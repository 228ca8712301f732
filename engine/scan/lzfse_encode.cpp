// LZFSE / LZVN encoder: stored (`bvx-`), LZVN (`bvxn`) and LZFSE v2 (`bvx2`) blocks.
#include <algorithm>
#include <cstring>
#include <vector>

#include "engine/scan/lzfse.h"
#include "engine/scan/lzfse_internal.h"

namespace okrobot::scan {

using namespace lzfse_detail;

namespace {

// Largest payload of one stored block; larger inputs are split.
constexpr std::size_t kStoredBlockMax = std::size_t{1} << 30;

void appendU32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  const std::size_t at = out.size();
  out.resize(at + 4);
  storeU32(out.data() + at, v);
}

void encodeStored(std::span<const std::uint8_t> in, std::vector<std::uint8_t>& out) {
  std::size_t pos = 0;
  while (pos < in.size()) {
    const std::size_t n = std::min(kStoredBlockMax, in.size() - pos);
    appendU32(out, kMagicRaw);
    appendU32(out, static_cast<std::uint32_t>(n));
    out.insert(out.end(), in.begin() + static_cast<std::ptrdiff_t>(pos), in.begin() + static_cast<std::ptrdiff_t>(pos + n));
    pos += n;
  }
}


// ---------------------------------------------------------------------------------------------
// LZ77 matcher: a hash table of 4-byte prefixes with 4 candidates per bucket, greedy parsing with
// backward extension. Positions are 32-bit offsets into one segment of the input.

constexpr int kHashBits = 14;
constexpr int kHashWays = 4;
constexpr std::uint32_t kEmpty = 0xffffffffu;
constexpr std::uint32_t kMinMatch = 4;
// Inputs are matched in segments of at most this size, so positions fit in 32 bits.
constexpr std::size_t kSegmentMax = std::size_t{1} << 30;

inline std::uint32_t hash4(std::uint32_t v) { return (v * 2654435761u) >> (32 - kHashBits); }

class Matcher {
 public:
  Matcher() : table_(std::size_t{1} << kHashBits << 2, kEmpty) {}

  // Parses data[begin, end) into commands "L literals starting at lit_pos, then M bytes copied
  // from D back", calling sink(lit_pos, L, M, D); the last call has M == 0. Matches never start
  // before `begin` nor reach further back than max_dist.
  template <class Sink>
  void run(const std::uint8_t* data, std::uint32_t begin, std::uint32_t end, std::uint32_t max_dist, Sink&& sink) {
    std::uint32_t pos = begin;
    std::uint32_t lit_start = begin;
    while (pos < end && end - pos > kMinMatch) {
      const std::uint32_t v = loadU32(data + pos);
      std::uint32_t* bucket = &table_[static_cast<std::size_t>(hash4(v)) * kHashWays];
      std::uint32_t best_len = 0;
      std::uint32_t best_src = 0;
      for (int w = 0; w < kHashWays; ++w) {
        const std::uint32_t c = bucket[w];
        if (c == kEmpty || c < begin || c >= pos || pos - c > max_dist) continue;
        if (loadU32(data + c) != v) continue;
        std::uint32_t len = 4;
        const std::uint32_t limit = end - pos;
        while (len + 8 <= limit) {
          const std::uint64_t x = loadU64(data + c + len) ^ loadU64(data + pos + len);
          if (x != 0) {
            len += static_cast<std::uint32_t>(__builtin_ctzll(x) >> 3);
            goto done;
          }
          len += 8;
        }
        while (len < limit && data[c + len] == data[pos + len]) ++len;
      done:
        if (len > best_len) {
          best_len = len;
          best_src = c;
        }
      }
      insert(bucket, pos);
      if (best_len < kMinMatch) {
        pos += 1 + ((pos - lit_start) >> 6);  // step faster through data that does not match
        continue;
      }
      std::uint32_t src = best_src;
      while (pos > lit_start && src > begin && data[src - 1] == data[pos - 1]) {
        --pos;
        --src;
        ++best_len;
      }
      sink(lit_start, pos - lit_start, best_len, pos - src);
      const std::uint32_t match_end = pos + best_len;
      const std::uint32_t hash_end = end - pos >= kMinMatch ? std::min(match_end, end - kMinMatch) : pos;
      for (std::uint32_t p = pos + 1; p < hash_end; ++p) {
        insert(&table_[static_cast<std::size_t>(hash4(loadU32(data + p))) * kHashWays], p);
      }
      pos = match_end;
      lit_start = pos;
    }
    sink(lit_start, end - lit_start, 0, 0);
  }

 private:
  static void insert(std::uint32_t* bucket, std::uint32_t pos) {
    bucket[3] = bucket[2];
    bucket[2] = bucket[1];
    bucket[1] = bucket[0];
    bucket[0] = pos;
  }

  std::vector<std::uint32_t> table_;
};

// ---------------------------------------------------------------------------------------------
// LZVN

constexpr std::size_t kLzvnBlockMax = std::size_t{1} << 20;
constexpr std::uint32_t kLzvnMaxDistance = 0xffff;

class LzvnWriter {
 public:
  LzvnWriter(const std::uint8_t* data, std::vector<std::uint8_t>& out) : data_(data), out_(out) {}

  void command(std::uint32_t lit_pos, std::uint32_t l, std::uint32_t m, std::uint32_t d) {
    if (m == 0) {
      literals(lit_pos, l);
      return;
    }
    const std::uint32_t tail = l & 3;
    literals(lit_pos, l - tail);
    lit_pos += l - tail;
    l = tail;
    if (d == d_prev_ && l == 0) {
      matchOnly(m);
      return;
    }
    const std::uint32_t max_m = 10 - 2 * l;  // the opcode space left by the literal count
    std::uint32_t m1 = 0;
    if (d == d_prev_) {
      m1 = std::min(m, max_m);
      put(static_cast<std::uint8_t>((l << 6) | ((m1 - 3) << 3) | 6));
    } else if (d < 1536 && m <= max_m) {
      m1 = m;
      put(static_cast<std::uint8_t>((l << 6) | ((m1 - 3) << 3) | (d >> 8)));
      put(static_cast<std::uint8_t>(d & 0xff));
    } else if (d < 16384) {
      m1 = std::min<std::uint32_t>(m, 34);
      const std::uint32_t x = m1 - 3;
      const std::uint32_t w = (d << 2) | (x & 3);
      put(static_cast<std::uint8_t>(0xa0 | (l << 3) | (x >> 2)));
      put(static_cast<std::uint8_t>(w & 0xff));
      put(static_cast<std::uint8_t>(w >> 8));
    } else {
      m1 = std::min(m, max_m);
      put(static_cast<std::uint8_t>((l << 6) | ((m1 - 3) << 3) | 7));
      put(static_cast<std::uint8_t>(d & 0xff));
      put(static_cast<std::uint8_t>(d >> 8));
    }
    out_.insert(out_.end(), data_ + lit_pos, data_ + lit_pos + l);
    d_prev_ = d;
    matchOnly(m - m1);
  }

  void endOfStream() {
    put(0x06);
    for (int i = 0; i < 7; ++i) put(0);
  }

 private:
  void put(std::uint8_t b) { out_.push_back(b); }

  void literals(std::uint32_t pos, std::uint32_t n) {
    while (n > 0) {
      const std::uint32_t c = std::min<std::uint32_t>(n, 271);
      if (c >= 16) {
        put(0xe0);
        put(static_cast<std::uint8_t>(c - 16));
      } else {
        put(static_cast<std::uint8_t>(0xe0 | c));
      }
      out_.insert(out_.end(), data_ + pos, data_ + pos + c);
      pos += c;
      n -= c;
    }
  }

  void matchOnly(std::uint32_t m) {
    while (m > 0) {
      const std::uint32_t c = std::min<std::uint32_t>(m, 271);
      if (c >= 16) {
        put(0xf0);
        put(static_cast<std::uint8_t>(c - 16));
      } else {
        put(static_cast<std::uint8_t>(0xf0 | c));
      }
      m -= c;
    }
  }

  const std::uint8_t* data_;
  std::vector<std::uint8_t>& out_;
  std::uint32_t d_prev_ = 0;
};

void encodeLzvn(std::span<const std::uint8_t> in, std::vector<std::uint8_t>& out) {
  Matcher matcher;
  for (std::size_t seg = 0; seg < in.size(); seg += kSegmentMax) {
    const std::uint8_t* data = in.data() + seg;
    const std::size_t seg_size = std::min(kSegmentMax, in.size() - seg);
    for (std::size_t b = 0; b < seg_size; b += kLzvnBlockMax) {
      const std::size_t n = std::min(kLzvnBlockMax, seg_size - b);
      const std::size_t header_at = out.size();
      appendU32(out, kMagicLzvn);
      appendU32(out, static_cast<std::uint32_t>(n));
      appendU32(out, 0);  // payload size, patched below
      // Each block is self-contained (no match reaches into an earlier block).
      LzvnWriter writer(data, out);
      matcher.run(data, static_cast<std::uint32_t>(b), static_cast<std::uint32_t>(b + n), kLzvnMaxDistance,
                  [&](std::uint32_t lit_pos, std::uint32_t l, std::uint32_t m, std::uint32_t d) {
                    writer.command(lit_pos, l, m, d);
                  });
      writer.endOfStream();
      if (out.size() - header_at > n + 8) {
        // Incompressible: a stored block is smaller.
        out.resize(header_at);
        encodeStored(std::span<const std::uint8_t>(data + b, n), out);
        continue;
      }
      storeU32(out.data() + header_at + 8, static_cast<std::uint32_t>(out.size() - header_at - 12));
    }
  }
}

// ---------------------------------------------------------------------------------------------
// LZFSE (bvx2)

// Normalizes symbol counts to frequencies summing to exactly nstates, every used symbol >= 1.
void normalizeFreq(const std::uint32_t* counts, int nsymbols, int nstates, std::uint16_t* freq) {
  std::uint64_t total = 0;
  for (int i = 0; i < nsymbols; ++i) total += counts[i];
  std::fill(freq, freq + nsymbols, std::uint16_t{0});
  if (total == 0) {
    freq[0] = static_cast<std::uint16_t>(nstates);
    return;
  }
  int sum = 0;
  int max_sym = 0;
  for (int i = 0; i < nsymbols; ++i) {
    if (counts[i] == 0) continue;
    const std::uint64_t f = counts[i] * static_cast<std::uint64_t>(nstates) / total;
    freq[i] = static_cast<std::uint16_t>(std::max<std::uint64_t>(1, f));
    sum += freq[i];
    if (counts[i] > counts[max_sym]) max_sym = i;
  }
  // Hand out the rounding remainder to the symbols with the largest fractional parts.
  while (sum < nstates) {
    int best = max_sym;
    std::uint64_t best_frac = 0;
    for (int i = 0; i < nsymbols; ++i) {
      if (counts[i] == 0) continue;
      const std::uint64_t scaled = counts[i] * static_cast<std::uint64_t>(nstates);
      const std::uint64_t want = scaled;  // compare counts[i]*nstates against freq[i]*total
      const std::uint64_t have = static_cast<std::uint64_t>(freq[i]) * total;
      if (want > have && want - have > best_frac) {
        best_frac = want - have;
        best = i;
      }
    }
    ++freq[best];
    ++sum;
  }
  while (sum > nstates) {
    int big = -1;
    for (int i = 0; i < nsymbols; ++i) {
      if (freq[i] > 1 && (big < 0 || freq[i] > freq[big])) big = i;
    }
    --freq[big];
    --sum;
  }
}

struct EncoderEntry {
  std::int32_t s0 = 0;
  std::int32_t k = 0;
  std::int32_t delta0 = 0;
  std::int32_t delta1 = 0;
};

void buildEncoderTable(const std::uint16_t* freq, int nsymbols, int nstates, EncoderEntry* table) {
  int offset = 0;
  const int n_clz = __builtin_clz(static_cast<unsigned>(nstates));
  for (int i = 0; i < nsymbols; ++i) {
    const int f = freq[i];
    if (f == 0) continue;
    const int k = __builtin_clz(static_cast<unsigned>(f)) - n_clz;
    table[i].s0 = (f << k) - nstates;
    table[i].k = k;
    table[i].delta0 = offset - f + (nstates >> k);
    table[i].delta1 = k > 0 ? offset - f + (nstates >> (k - 1)) : 0;
    offset += f;
  }
}

// Forward bit writer; the decoder reads it back to front.
class BitWriter {
 public:
  explicit BitWriter(std::vector<std::uint8_t>& out) : out_(out) {}

  void push(int n, std::uint64_t bits) {
    accum_ |= bits << nbits_;
    nbits_ += n;
  }
  void flush() {
    const int nbytes = nbits_ >> 3;
    for (int i = 0; i < nbytes; ++i) out_.push_back(static_cast<std::uint8_t>(accum_ >> (8 * i)));
    if (nbytes == 8) accum_ = 0;
    else accum_ >>= 8 * nbytes;
    nbits_ -= 8 * nbytes;
  }
  // Writes the last partial byte; returns the final bit count in [-7, 0] for the header.
  int finish() {
    const int nbytes = (nbits_ + 7) >> 3;
    for (int i = 0; i < nbytes; ++i) out_.push_back(static_cast<std::uint8_t>(accum_ >> (8 * i)));
    accum_ = 0;
    nbits_ -= 8 * nbytes;
    return nbits_;
  }

 private:
  std::vector<std::uint8_t>& out_;
  std::uint64_t accum_ = 0;
  int nbits_ = 0;
};

inline void fseEncode(std::uint32_t& state, const EncoderEntry& e, BitWriter& out) {
  const bool hi = static_cast<std::int32_t>(state) >= e.s0;
  const int nbits = hi ? e.k : e.k - 1;
  const std::int32_t delta = hi ? e.delta0 : e.delta1;
  out.push(nbits, state & ((1u << nbits) - 1));
  state = static_cast<std::uint32_t>(delta + static_cast<std::int32_t>(state >> nbits));
}

inline int lSymbol(std::uint32_t l) { return l < 16 ? static_cast<int>(l) : l < 20 ? 16 : l < 28 ? 17 : l < 60 ? 18 : 19; }
inline int mSymbol(std::uint32_t m) { return m < 16 ? static_cast<int>(m) : m < 24 ? 16 : m < 56 ? 17 : m < 312 ? 18 : 19; }
inline int dSymbol(std::uint32_t d) {
  return static_cast<int>(std::upper_bound(kBase.d, kBase.d + kDSymbols, static_cast<std::int32_t>(d)) - kBase.d) - 1;
}

// Prefix code of a v2 header frequency (inverse of the decoder's table): returns bit count.
inline int freqCode(int v, std::uint32_t& code) {
  if (v == 0) { code = 0; return 2; }
  if (v == 1) { code = 2; return 2; }
  if (v == 2) { code = 1; return 3; }
  if (v == 3) { code = 5; return 3; }
  if (v < 8) { code = (static_cast<std::uint32_t>(v - 4) << 3) | 3; return 5; }
  if (v < 24) { code = (static_cast<std::uint32_t>(v - 8) << 4) | 7; return 8; }
  code = (static_cast<std::uint32_t>(v - 24) << 4) | 15;
  return 14;
}

struct Triple {
  std::uint32_t l;
  std::uint32_t m;
  std::uint32_t d;   // match distance (meaningless when m == 0)
  std::uint32_t at;  // bytes of the segment produced before this triple
};

class LzfseWriter {
 public:
  LzfseWriter(const std::uint8_t* data, std::vector<std::uint8_t>& out) : data_(data), out_(out) {
    literals_.reserve(kLiteralsPerBlock);
    triples_.reserve(kMatchesPerBlock);
  }

  void command(std::uint32_t lit_pos, std::uint32_t l, std::uint32_t m, std::uint32_t d) {
    while (l > 0 || m > 0) {
      if (triples_.size() == static_cast<std::size_t>(kMatchesPerBlock) ||
          (l > 0 && literals_.size() == static_cast<std::size_t>(kLiteralsPerBlock))) {
        flush();
      }
      if (triples_.empty()) block_start_ = lit_pos;  // lit_pos tracks the raw position
      const std::uint32_t room = static_cast<std::uint32_t>(kLiteralsPerBlock - literals_.size());
      const std::uint32_t lc = std::min({l, kMaxLValue, room});
      const std::uint32_t mc = lc == l ? std::min(m, kMaxMValue) : 0;
      literals_.insert(literals_.end(), data_ + lit_pos, data_ + lit_pos + lc);
      triples_.push_back({lc, mc, d, lit_pos});
      raw_ += lc + mc;
      lit_pos += lc + mc;  // once mc > 0 no literals are left, so this only tracks the position
      l -= lc;
      m -= mc;
    }
  }

  void flush() {
    if (triples_.empty()) return;
    const std::size_t block_at = out_.size();
    encodeBlock();
    if (out_.size() - block_at > static_cast<std::size_t>(raw_) + 8) {
      // Incompressible: a stored block is smaller (matches may still refer into it later).
      out_.resize(block_at);
      encodeStored(std::span<const std::uint8_t>(data_ + block_start_, raw_), out_);
    }
    literals_.clear();
    triples_.clear();
    raw_ = 0;
  }

 private:
  void encodeBlock() {
    // Literals, padded to a multiple of 4 (at least 4) for the four interleaved states.
    std::size_t n_lit = std::max<std::size_t>(4, (literals_.size() + 3) & ~std::size_t{3});
    literals_.resize(n_lit, 0);

    std::uint32_t lit_counts[kLiteralSymbols] = {};
    for (std::uint8_t b : literals_) ++lit_counts[b];
    std::uint32_t l_counts[kLSymbols] = {}, m_counts[kMSymbols] = {}, d_counts[kDSymbols] = {};
    std::vector<std::uint32_t> coded_d(triples_.size());
    codeDistances(coded_d);
    for (std::size_t i = 0; i < triples_.size(); ++i) {
      const Triple& t = triples_[i];
      const std::uint32_t cd = coded_d[i];
      ++l_counts[lSymbol(t.l)];
      ++m_counts[mSymbol(t.m)];
      ++d_counts[dSymbol(cd)];
    }
    std::uint16_t freq[kFreqCount];
    std::uint16_t* l_freq = freq;
    std::uint16_t* m_freq = l_freq + kLSymbols;
    std::uint16_t* d_freq = m_freq + kMSymbols;
    std::uint16_t* lit_freq = d_freq + kDSymbols;
    normalizeFreq(l_counts, kLSymbols, kLStates, l_freq);
    normalizeFreq(m_counts, kMSymbols, kMStates, m_freq);
    normalizeFreq(d_counts, kDSymbols, kDStates, d_freq);
    normalizeFreq(lit_counts, kLiteralSymbols, kLiteralStates, lit_freq);

    EncoderEntry lit_table[kLiteralSymbols], l_table[kLSymbols], m_table[kMSymbols], d_table[kDSymbols];
    buildEncoderTable(lit_freq, kLiteralSymbols, kLiteralStates, lit_table);
    buildEncoderTable(l_freq, kLSymbols, kLStates, l_table);
    buildEncoderTable(m_freq, kMSymbols, kMStates, m_table);
    buildEncoderTable(d_freq, kDSymbols, kDStates, d_table);

    // Header placeholder: fixed part, then the frequency tables.
    const std::size_t header_at = out_.size();
    out_.resize(header_at + kV2FixedHeaderSize);
    {
      std::uint64_t accum = 0;
      int nbits = 0;
      for (int i = 0; i < kFreqCount; ++i) {
        std::uint32_t code = 0;
        const int n = freqCode(freq[i], code);
        accum |= static_cast<std::uint64_t>(code) << nbits;
        nbits += n;
        while (nbits >= 8) {
          out_.push_back(static_cast<std::uint8_t>(accum));
          accum >>= 8;
          nbits -= 8;
        }
      }
      if (nbits > 0) out_.push_back(static_cast<std::uint8_t>(accum));
    }
    const std::size_t header_size = out_.size() - header_at;

    // Literal stream, last group first.
    const std::size_t lit_at = out_.size();
    std::uint32_t ls[4] = {0, 0, 0, 0};
    BitWriter lit_out(out_);
    for (std::size_t i = n_lit; i > 0; i -= 4) {
      fseEncode(ls[3], lit_table[literals_[i - 1]], lit_out);
      fseEncode(ls[2], lit_table[literals_[i - 2]], lit_out);
      fseEncode(ls[1], lit_table[literals_[i - 3]], lit_out);
      fseEncode(ls[0], lit_table[literals_[i - 4]], lit_out);
      lit_out.flush();
    }
    const int literal_bits = lit_out.finish();
    const std::size_t lit_payload = out_.size() - lit_at;

    // L, M, D stream, last triple first; within a triple D, M, L (the decoder reads L first).
    const std::size_t lmd_at = out_.size();
    std::uint32_t l_state = 0, m_state = 0, d_state = 0;
    BitWriter lmd_out(out_);
    for (std::size_t i = triples_.size(); i-- > 0;) {
      const Triple& t = triples_[i];
      const int ds = dSymbol(coded_d[i]);
      lmd_out.push(kBase.d_bits[ds], coded_d[i] - static_cast<std::uint32_t>(kBase.d[ds]));
      fseEncode(d_state, d_table[ds], lmd_out);
      const int ms = mSymbol(t.m);
      lmd_out.push(kMExtraBits[ms], t.m - static_cast<std::uint32_t>(kBase.m[ms]));
      fseEncode(m_state, m_table[ms], lmd_out);
      const int lsym = lSymbol(t.l);
      lmd_out.push(kLExtraBits[lsym], t.l - static_cast<std::uint32_t>(kBase.l[lsym]));
      fseEncode(l_state, l_table[lsym], lmd_out);
      lmd_out.flush();
    }
    const int lmd_bits = lmd_out.finish();
    const std::size_t lmd_payload = out_.size() - lmd_at;

    std::uint8_t* h = out_.data() + header_at;
    storeU32(h, kMagicV2);
    storeU32(h + 4, raw_);
    const std::uint64_t w0 = static_cast<std::uint64_t>(n_lit) | (static_cast<std::uint64_t>(lit_payload) << 20) |
                             (static_cast<std::uint64_t>(triples_.size()) << 40) |
                             (static_cast<std::uint64_t>(literal_bits + 7) << 60);
    const std::uint64_t w1 = static_cast<std::uint64_t>(ls[0]) | (static_cast<std::uint64_t>(ls[1]) << 10) |
                             (static_cast<std::uint64_t>(ls[2]) << 20) | (static_cast<std::uint64_t>(ls[3]) << 30) |
                             (static_cast<std::uint64_t>(lmd_payload) << 40) |
                             (static_cast<std::uint64_t>(lmd_bits + 7) << 60);
    const std::uint64_t w2 = static_cast<std::uint64_t>(header_size) | (static_cast<std::uint64_t>(l_state) << 32) |
                             (static_cast<std::uint64_t>(m_state) << 42) | (static_cast<std::uint64_t>(d_state) << 52);
    storeU64(h + 8, w0);
    storeU64(h + 16, w1);
    storeU64(h + 24, w2);
  }

  // Chooses the D each triple sends. The decoder checks D on every triple, M = 0 included, and
  // starts each block with no distance (so a first D of 0, "repeat", is refused), and it refuses
  // any D larger than the bytes produced once the triple's literals are out. So: a repeated
  // distance is sent as 0; a literal-only triple sends 0 once the block has a distance, and
  // before that the block's next match distance when it is already valid (that match then sends
  // 0), else 1 (valid: the triple's literals come first).
  void codeDistances(std::vector<std::uint32_t>& coded_d) const {
    std::uint32_t prev = 0;  // 0: the block has no distance yet
    for (std::size_t i = 0; i < triples_.size(); ++i) {
      const Triple& t = triples_[i];
      std::uint32_t d = t.d;
      if (t.m == 0) {
        if (prev != 0) {
          coded_d[i] = 0;
          continue;
        }
        d = 1;
        for (std::size_t j = i + 1; j < triples_.size(); ++j) {
          if (triples_[j].m == 0) continue;
          if (triples_[j].d <= t.at + t.l) d = triples_[j].d;
          break;
        }
      }
      coded_d[i] = d == prev ? 0 : d;
      prev = d;
    }
  }

  const std::uint8_t* data_;
  std::vector<std::uint8_t>& out_;
  std::vector<std::uint8_t> literals_;
  std::vector<Triple> triples_;
  std::uint32_t raw_ = 0;
  std::uint32_t block_start_ = 0;  // input position of the block's first byte
};

void encodeLzfse(std::span<const std::uint8_t> in, std::vector<std::uint8_t>& out) {
  Matcher matcher;
  for (std::size_t seg = 0; seg < in.size(); seg += kSegmentMax) {
    const std::uint8_t* data = in.data() + seg;
    const std::size_t seg_size = std::min(kSegmentMax, in.size() - seg);
    // Matches may reach into earlier blocks of the same segment (as in the reference encoder):
    // the decoder keeps the whole output as history.
    LzfseWriter writer(data, out);
    matcher.run(data, 0, static_cast<std::uint32_t>(seg_size), kMaxDValue,
                [&](std::uint32_t lit_pos, std::uint32_t l, std::uint32_t m, std::uint32_t d) {
                  writer.command(lit_pos, l, m, d);
                });
    writer.flush();
  }
}

}  // namespace

std::vector<std::uint8_t> lzfseEncode(std::span<const std::uint8_t> in, LzfseEncoding encoding) {
  std::vector<std::uint8_t> out;
  out.reserve(in.size() + in.size() / 64 + 16);
  switch (encoding) {
    case LzfseEncoding::stored:
      encodeStored(in, out);
      break;
    case LzfseEncoding::lzvn:
      encodeLzvn(in, out);
      break;
    case LzfseEncoding::lzfse:
      encodeLzfse(in, out);
      break;
  }
  appendU32(out, kMagicEnd);
  return out;
}

}  // namespace okrobot::scan
