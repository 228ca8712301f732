#pragma once
/// A strict, independent LZFSE stream checker for the tests (and the encoder fuzz target).
///
/// Written from the format description (../shared/REFERENCE.md section 3 and the reference's
/// documented decoding rules), sharing no code with engine/scan: its own bit reader (a bit
/// cursor walking down from the end of each stream), its own FSE tables (state ranges laid out
/// in next-state order), its own base-value tables written out by hand, its own LZVN opcode
/// decoding. It decodes the stream and, beyond what a decoder needs, insists on what a
/// well-formed stream must be:
///   - every block kind and field in range; bvx2 frequency tables fill the header exactly, with
///     zero padding bits; every table sums to exactly its state count; every start state in range;
///   - every L, M, D triple valid by the reference decoder's rule (each block starts with no
///     distance, D = 0 repeats, and D <= bytes produced + L on every triple, M = 0 included),
///     literal lengths within the block's literals, output within the block's declared size;
///   - every FSE bit stream consumed to its first bit, or to at most 64 zero bits below it (the
///     reference encoder's padding); no stray bits above its top;
///   - n_literals a multiple of 4 with fewer than 4 left unused (4 when the block has none);
///   - LZVN: defined opcodes only, no distance 0 or before the output start, the block's payload
///     ending exactly 8 bytes after its end-of-stream opcode and its output at its declared size;
///   - the stream ends with `bvx$` and nothing after it.
/// Header-only so that the unit tests and the fuzz target share it.

#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace okrobot::scan::strict {

/// Outcome of checkStream: `ok` with the decoded bytes, or the first rule broken in `error`.
struct CheckResult {
  bool ok = false;                   ///< true if the stream obeys every rule above
  std::string error;                 ///< the rule broken and the byte offset, when !ok
  std::vector<std::uint8_t> output;  ///< the decoded bytes (what was decoded so far, when !ok)
};

namespace detail {

struct Broken : std::runtime_error {
  using std::runtime_error::runtime_error;
};

[[noreturn]] inline void fail(const std::string& what, std::size_t offset) {
  throw Broken(what + " (byte " + std::to_string(offset) + ")");
}

inline std::uint64_t le(std::span<const std::uint8_t> in, std::size_t at, int nbytes) {
  if (at + static_cast<std::size_t>(nbytes) > in.size()) fail("field runs past the end of the input", at);
  std::uint64_t v = 0;
  for (int i = nbytes - 1; i >= 0; --i) v = (v << 8) | in[at + static_cast<std::size_t>(i)];
  return v;
}

// A bit stream read from its top bit down: bit i of the stream is bit (i % 8) of byte i / 8.
class DownReader {
 public:
  DownReader(std::span<const std::uint8_t> bytes, int final_bits, std::size_t offset)
      : bytes_(bytes), offset_(offset) {
    if (final_bits < -7 || final_bits > 0) fail("final bit count outside [-7, 0]", offset);
    const std::int64_t total = 8 * static_cast<std::int64_t>(bytes.size()) + final_bits;
    if (total < 0) fail("empty bit stream with a negative final bit count", offset);
    cursor_ = total;
    for (std::int64_t b = total; b < 8 * static_cast<std::int64_t>(bytes.size()); ++b) {
      if (bit(b)) fail("bit set above the stream's top", offset);
    }
  }

  std::uint32_t take(int n) {
    if (n == 0) return 0;
    if (cursor_ < n) fail("bit stream read past its first bit", offset_);
    std::uint32_t v = 0;
    for (int i = 0; i < n; ++i) v = (v << 1) | static_cast<std::uint32_t>(bit(cursor_ - 1 - i));
    cursor_ -= n;
    return v;
  }

  // The reference encoder starts its L/M/D stream with 8 zero bytes, so up to 64 zero bits may
  // remain below the last symbol; anything else left over is a broken stream.
  void expectDone(const char* what) const {
    if (cursor_ > 64)
      fail(std::string(what) + " stream has " + std::to_string(cursor_) + " bits left over", offset_);
    for (std::int64_t b = 0; b < cursor_; ++b) {
      if (bit(b)) fail(std::string(what) + " stream's left-over bits are not zero", offset_);
    }
  }

 private:
  int bit(std::int64_t i) const { return (bytes_[static_cast<std::size_t>(i >> 3)] >> (i & 7)) & 1; }

  std::span<const std::uint8_t> bytes_;
  std::size_t offset_;
  std::int64_t cursor_ = 0;
};

// One decoding-table state: its symbol, how many bits pick the next state, and the first next
// state of its range.
struct State {
  int symbol;
  int nbits;
  int first;
};

// For a symbol owning f of the n states (n a power of two), the next-state ranges of its states
// tile [0, n): the last states take the narrow ranges (2^(k-1)) from the bottom up, the first
// ones the wide ranges (2^k) above them, with k the least such that f * 2^k >= n.
inline std::vector<State> buildTable(const std::vector<int>& freq, int n, const char* what,
                                     std::size_t offset) {
  long sum = 0;
  for (int f : freq) sum += f;
  if (sum != n)
    fail(std::string(what) + " frequencies sum to " + std::to_string(sum) + ", not " + std::to_string(n),
         offset);
  std::vector<State> table;
  table.reserve(static_cast<std::size_t>(n));
  for (std::size_t s = 0; s < freq.size(); ++s) {
    const int f = freq[s];
    if (f == 0) continue;
    int k = 0;
    while ((f << k) < n) ++k;
    const int wide = (2 * n >> k) - f;  // states with k bits
    std::vector<State> mine(static_cast<std::size_t>(f));
    int next = 0;
    for (int j = wide; j < f; ++j) {
      mine[static_cast<std::size_t>(j)] = {static_cast<int>(s), k - 1, next};
      next += 1 << (k - 1);
    }
    for (int j = 0; j < wide; ++j) {
      mine[static_cast<std::size_t>(j)] = {static_cast<int>(s), k, next};
      next += 1 << k;
    }
    if (next != n) fail(std::string(what) + " table does not tile its states", offset);
    table.insert(table.end(), mine.begin(), mine.end());
  }
  return table;
}

inline int step(int& state, const std::vector<State>& table, DownReader& in) {
  const State& e = table.at(static_cast<std::size_t>(state));
  state = e.first + static_cast<int>(in.take(e.nbits));
  if (state < 0 || state >= static_cast<int>(table.size())) fail("FSE state left its table", 0);
  return e.symbol;
}

// Base values and extra bits of the L, M and D symbols, written out from the format description.
inline constexpr int kLBase[20] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 20, 28, 60};
inline constexpr int kLBits[20] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 2, 3, 5, 8};
inline constexpr int kMBase[20] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 24, 56, 312};
inline constexpr int kMBits[20] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 3, 5, 8, 11};
inline int dBits(int s) { return s < 4 ? 0 : (s - 4) / 4 + 1; }
inline int dBase(int s) {
  int base = 0;
  for (int i = 0; i < s; ++i) base += 1 << dBits(i);
  return base;
}

struct Lzfse {
  std::uint32_t n_raw = 0, n_literals = 0, n_matches = 0, lit_payload = 0, lmd_payload = 0;
  int literal_bits = 0, lmd_bits = 0;
  int lit_state[4] = {};
  int l_state = 0, m_state = 0, d_state = 0;
  std::vector<int> freq;  // 20 L, 20 M, 64 D, 256 literal
  std::size_t header_size = 0;
};

// The v2 frequency prefix code, read from the low bits up.
inline int readFreq(std::span<const std::uint8_t> hdr, std::size_t& bitpos, std::size_t offset) {
  auto bit = [&]() -> int {
    if (bitpos >= 8 * hdr.size()) fail("bvx2 frequency tables run past the header", offset);
    const int b = (hdr[bitpos >> 3] >> (bitpos & 7)) & 1;
    ++bitpos;
    return b;
  };
  auto bits = [&](int n) {
    int v = 0;
    for (int i = 0; i < n; ++i) v |= bit() << i;
    return v;
  };
  if (bit() == 0) return bit();        // x0: 2 bits, 0 or 1
  if (bit() == 0) return 2 + bit();    // 01 then one bit: 2 or 3
  if (bit() == 0) return 4 + bits(2);  // 011 then two bits: 4..7
  if (bit() == 0) return 8 + bits(4);  // 0111 then four bits: 8..23
  return 24 + bits(10);                // 1111 then ten bits: 24..1047
}

inline Lzfse parseHeader(std::span<const std::uint8_t> in, std::size_t at, bool v2) {
  Lzfse h;
  h.freq.assign(360, 0);
  h.n_raw = static_cast<std::uint32_t>(le(in, at + 4, 4));
  if (v2) {
    const std::uint64_t w0 = le(in, at + 8, 8), w1 = le(in, at + 16, 8), w2 = le(in, at + 24, 8);
    auto field = [](std::uint64_t w, int from, int n) {
      return static_cast<std::uint32_t>((w >> from) & ((1ull << n) - 1));
    };
    h.n_literals = field(w0, 0, 20);
    h.lit_payload = field(w0, 20, 20);
    h.n_matches = field(w0, 40, 20);
    h.literal_bits = static_cast<int>(field(w0, 60, 3)) - 7;
    if (field(w0, 63, 1) != 0) fail("bvx2 word 0 has its top bit set", at + 8);
    for (int i = 0; i < 4; ++i) h.lit_state[i] = static_cast<int>(field(w1, 10 * i, 10));
    h.lmd_payload = field(w1, 40, 20);
    h.lmd_bits = static_cast<int>(field(w1, 60, 3)) - 7;
    if (field(w1, 63, 1) != 0) fail("bvx2 word 1 has its top bit set", at + 16);
    h.header_size = field(w2, 0, 32);
    h.l_state = static_cast<int>(field(w2, 32, 10));
    h.m_state = static_cast<int>(field(w2, 42, 10));
    h.d_state = static_cast<int>(field(w2, 52, 10));
    if (field(w2, 62, 2) != 0) fail("bvx2 word 2 has its top bits set", at + 24);
    if (h.header_size < 32 || at + h.header_size > in.size()) fail("bvx2 header size out of range", at + 24);
    const auto tables = in.subspan(at + 32, h.header_size - 32);
    std::size_t bitpos = 0;
    for (int& f : h.freq) f = readFreq(tables, bitpos, at + 32);
    if ((bitpos + 7) / 8 != tables.size())
      fail("bvx2 frequency tables do not end where the header does", at + 32);
    for (std::size_t b = bitpos; b < 8 * tables.size(); ++b) {
      if ((tables[b >> 3] >> (b & 7)) & 1) fail("bvx2 header padding bits are not zero", at + 32 + (b >> 3));
    }
  } else {
    const auto payload = static_cast<std::uint32_t>(le(in, at + 8, 4));
    h.n_literals = static_cast<std::uint32_t>(le(in, at + 12, 4));
    h.n_matches = static_cast<std::uint32_t>(le(in, at + 16, 4));
    h.lit_payload = static_cast<std::uint32_t>(le(in, at + 20, 4));
    h.lmd_payload = static_cast<std::uint32_t>(le(in, at + 24, 4));
    h.literal_bits = static_cast<std::int32_t>(le(in, at + 28, 4));
    for (int i = 0; i < 4; ++i) h.lit_state[i] = static_cast<int>(le(in, at + 32 + 2 * i, 2));
    h.lmd_bits = static_cast<std::int32_t>(le(in, at + 40, 4));
    h.l_state = static_cast<int>(le(in, at + 44, 2));
    h.m_state = static_cast<int>(le(in, at + 46, 2));
    h.d_state = static_cast<int>(le(in, at + 48, 2));
    for (int i = 0; i < 360; ++i)
      h.freq[static_cast<std::size_t>(i)] = static_cast<int>(le(in, at + 50 + 2 * i, 2));
    h.header_size = 772;
    if (static_cast<std::uint64_t>(h.lit_payload) + h.lmd_payload != payload)
      fail("bvx1 payload parts disagree", at + 8);
  }
  return h;
}

inline std::size_t checkLzfseBlock(std::span<const std::uint8_t> in, std::size_t at, bool v2,
                                   std::vector<std::uint8_t>& out, std::size_t max_out) {
  const Lzfse h = parseHeader(in, at, v2);
  if (h.n_raw > max_out - out.size()) fail("block exceeds the output limit", at);
  if (h.n_literals > 40000) fail("more than 40000 literals in a block", at);
  if (h.n_matches > 10000) fail("more than 10000 triples in a block", at);
  if (h.n_literals % 4 != 0) fail("n_literals is not a multiple of 4", at);
  for (int s : h.lit_state) {
    if (s >= 1024) fail("literal start state out of range", at);
  }
  if (h.l_state >= 64 || h.m_state >= 64 || h.d_state >= 256) fail("L/M/D start state out of range", at);
  const std::size_t lit_at = at + h.header_size;
  const std::size_t lmd_at = lit_at + h.lit_payload;
  const std::size_t end = lmd_at + h.lmd_payload;
  if (end > in.size()) fail("block payload runs past the end of the input", at);

  std::vector<std::uint8_t> literals(h.n_literals);
  if (h.n_literals > 0) {
    const std::vector<int> lit_freq(h.freq.begin() + 104, h.freq.end());
    const auto table = buildTable(lit_freq, 1024, "literal", at);
    DownReader bits(in.subspan(lit_at, h.lit_payload), h.literal_bits, lit_at);
    int st[4] = {h.lit_state[0], h.lit_state[1], h.lit_state[2], h.lit_state[3]};
    for (std::size_t i = 0; i < literals.size(); ++i)
      literals[i] = static_cast<std::uint8_t>(step(st[i % 4], table, bits));
    bits.expectDone("literal");
  } else if (h.lit_payload != 0) {
    fail("literal payload without literals", at);
  }

  std::size_t used = 0;
  std::size_t produced = 0;
  if (h.n_matches > 0) {
    const std::vector<int> lf(h.freq.begin(), h.freq.begin() + 20);
    const std::vector<int> mf(h.freq.begin() + 20, h.freq.begin() + 40);
    const std::vector<int> df(h.freq.begin() + 40, h.freq.begin() + 104);
    const auto lt = buildTable(lf, 64, "L", at), mt = buildTable(mf, 64, "M", at),
               dt = buildTable(df, 256, "D", at);
    DownReader bits(in.subspan(lmd_at, h.lmd_payload), h.lmd_bits, lmd_at);
    int ls = h.l_state, ms = h.m_state, ds = h.d_state;
    std::int64_t d = -1;  // no distance yet in this block
    for (std::uint32_t i = 0; i < h.n_matches; ++i) {
      const int lsym = step(ls, lt, bits);
      const std::size_t l = static_cast<std::size_t>(kLBase[lsym]) + bits.take(kLBits[lsym]);
      const int msym = step(ms, mt, bits);
      const std::size_t m = static_cast<std::size_t>(kMBase[msym]) + bits.take(kMBits[msym]);
      const int dsym = step(ds, dt, bits);
      const std::int64_t coded = dBase(dsym) + static_cast<std::int64_t>(bits.take(dBits(dsym)));
      if (coded != 0) d = coded;
      const std::string which = "triple " + std::to_string(i) + " (L=" + std::to_string(l) +
                                " M=" + std::to_string(m) + " D=" + std::to_string(d) + ")";
      if (d < 0) fail(which + ": no distance yet in this block (the first coded D is 0)", at);
      if (static_cast<std::uint64_t>(d) > out.size() + l) {
        fail(which + ": D exceeds the " + std::to_string(out.size() + l) + " bytes produced", at);
      }
      if (l > literals.size() - used) fail(which + ": more literals than the block has", at);
      if (l + m > h.n_raw - produced) fail(which + ": output past the block's declared size", at);
      out.insert(out.end(), literals.begin() + static_cast<std::ptrdiff_t>(used),
                 literals.begin() + static_cast<std::ptrdiff_t>(used + l));
      used += l;
      for (std::size_t k = 0; k < m; ++k) out.push_back(out[out.size() - static_cast<std::size_t>(d)]);
      produced += l + m;
    }
    bits.expectDone("L/M/D");
  } else if (h.lmd_payload != 0) {
    fail("L/M/D payload without triples", at);
  }
  if (produced != h.n_raw)
    fail("block produces " + std::to_string(produced) + " bytes, declares " + std::to_string(h.n_raw), at);
  const std::size_t unused = literals.size() - used;
  if (!(unused < 4 || (used == 0 && unused == 4))) fail(std::to_string(unused) + " literals left unused", at);
  return end;
}

inline std::size_t checkLzvnBlock(std::span<const std::uint8_t> in, std::size_t at,
                                  std::vector<std::uint8_t>& out, std::size_t max_out) {
  const auto n_raw = static_cast<std::size_t>(le(in, at + 4, 4));
  const auto n_payload = static_cast<std::size_t>(le(in, at + 8, 4));
  if (n_raw > max_out - out.size()) fail("block exceeds the output limit", at);
  std::size_t p = at + 12;
  const std::size_t end = p + n_payload;
  if (end > in.size()) fail("bvxn payload runs past the end of the input", at);
  const std::size_t goal = out.size() + n_raw;
  std::size_t d_prev = 0;
  auto byte = [&](std::size_t i) -> std::size_t {
    if (i >= end) fail("LZVN opcode runs past the payload", i);
    return in[i];
  };
  for (;;) {
    const std::size_t op_at = p;
    const std::size_t op = byte(p);
    std::size_t lit = 0, len = 0, dist = d_prev;
    const std::size_t hi = op >> 4, lo3 = op & 7;
    if (op == 0x06) {
      if (end - p != 8) fail("LZVN end-of-stream is not the payload's last 8 bytes", p);
      break;
    } else if (op == 0x0e || op == 0x16) {
      p += 1;
      continue;
    } else if (hi == 0x7 || hi == 0xd || (op < 0x40 && lo3 == 6)) {
      fail("undefined LZVN opcode", p);
    } else if (op == 0xe0) {
      lit = byte(p + 1) + 16;
      p += 2;
    } else if (hi == 0xe) {
      lit = op & 15;
      p += 1;
    } else if (op == 0xf0) {
      len = byte(p + 1) + 16;
      p += 2;
    } else if (hi == 0xf) {
      len = op & 15;
      p += 1;
    } else if (op >= 0xa0 && op < 0xc0) {
      const std::size_t w = byte(p + 1) | (byte(p + 2) << 8);
      lit = (op >> 3) & 3;
      len = (((op & 7) << 2) | (w & 3)) + 3;
      dist = w >> 2;
      p += 3;
    } else {
      lit = op >> 6;
      len = ((op >> 3) & 7) + 3;
      if (lo3 == 7) {
        dist = byte(p + 1) | (byte(p + 2) << 8);
        p += 3;
      } else if (lo3 == 6) {
        p += 1;
      } else {
        dist = (lo3 << 8) | byte(p + 1);
        p += 2;
      }
    }
    if (lit > end - p) fail("LZVN literals run past the payload", op_at);
    if (out.size() + lit + len > goal) fail("LZVN output past the block's declared size", op_at);
    out.insert(out.end(), in.begin() + static_cast<std::ptrdiff_t>(p),
               in.begin() + static_cast<std::ptrdiff_t>(p + lit));
    p += lit;
    if (len > 0) {
      if (dist == 0 || dist > out.size()) fail("LZVN distance " + std::to_string(dist) + " invalid", op_at);
      for (std::size_t k = 0; k < len; ++k) out.push_back(out[out.size() - dist]);
      d_prev = dist;
    }
  }
  if (out.size() != goal) fail("bvxn block decodes to fewer bytes than declared", at);
  return end;
}

}  // namespace detail

/// Checks a whole stream against every rule listed at the top of this file; `max_out` caps the
/// decoded size. Never throws.
inline CheckResult checkStream(std::span<const std::uint8_t> in, std::size_t max_out) {
  CheckResult r;
  try {
    std::size_t p = 0;
    for (;;) {
      const auto magic = static_cast<std::uint32_t>(detail::le(in, p, 4));
      if (magic == 0x24787662) {  // bvx$
        if (p + 4 != in.size()) detail::fail("bytes after the end-of-stream block", p + 4);
        break;
      }
      if (magic == 0x2d787662) {  // bvx-
        const auto n = static_cast<std::size_t>(detail::le(in, p + 4, 4));
        if (p + 8 + n > in.size()) detail::fail("bvx- payload runs past the end", p);
        if (n > max_out - r.output.size()) detail::fail("block exceeds the output limit", p);
        r.output.insert(r.output.end(), in.begin() + static_cast<std::ptrdiff_t>(p + 8),
                        in.begin() + static_cast<std::ptrdiff_t>(p + 8 + n));
        p += 8 + n;
      } else if (magic == 0x6e787662) {  // bvxn
        p = detail::checkLzvnBlock(in, p, r.output, max_out);
      } else if (magic == 0x31787662 || magic == 0x32787662) {  // bvx1, bvx2
        p = detail::checkLzfseBlock(in, p, magic == 0x32787662, r.output, max_out);
      } else {
        detail::fail("unknown block magic", p);
      }
    }
    r.ok = true;
  } catch (const detail::Broken& e) {
    r.error = e.what();
  } catch (const std::out_of_range& e) {
    r.error = std::string("table index out of range: ") + e.what();
  }
  return r;
}

}  // namespace okrobot::scan::strict
