// LZFSE / LZVN decoder. Every read is bound-checked against the input span, every write against
// the block's declared size (itself checked against the caller's buffer), every FSE table against
// its state count and every match distance against the bytes already produced. Fast paths copy
// 8 or 16 bytes at a time only where both buffers have that much room left.
#include <algorithm>
#include <array>
#include <cstring>
#include <memory>
#include <vector>

#include "engine/scan/lzfse.h"
#include "engine/scan/lzfse_internal.h"

namespace okrobot::scan {

using namespace lzfse_detail;

namespace {

// ---------------------------------------------------------------------------------------------
// Byte copies shared by LZVN and LZFSE.

// Copy a match of `m` bytes from `d` bytes back. The caller has checked 0 < d <= dst - begin and
// dst + m <= end.
inline void copyMatch(std::uint8_t* dst, std::size_t d, std::size_t m, std::uint8_t* end) {
  const std::uint8_t* src = dst - d;
  if (static_cast<std::size_t>(end - dst) >= m + 16) {
    if (d >= 16) {
      // Long repeats (text, HTML, flat depth) are copied 16 bytes at a time; d >= 16 means no
      // chunk reads bytes it has not written yet.
      std::uint8_t* stop = dst + m;
      while (dst < stop) {
        std::memcpy(dst, src, 16);
        dst += 16;
        src += 16;
      }
      return;
    }
  }
  if (static_cast<std::size_t>(end - dst) >= m + 8) {
    if (d >= 8) {
      // Chunks never read bytes this loop has not written yet, because d >= 8.
      std::uint8_t* stop = dst + m;
      while (dst < stop) {
        std::memcpy(dst, src, 8);
        dst += 8;
        src += 8;
      }
      return;
    }
    // Short period: write the first bytes one by one, then copy 8 at a time from a multiple of
    // the period that is also a multiple of 8 (the pattern repeats with that period too). A
    // multiple of 8 makes every 8-byte load read exactly one earlier 8-byte store: a load
    // straddling two recent stores cannot be forwarded and stalls (periods 5, 6, 7 ran at 70 %
    // of the reference's speed with the smallest multiple >= 8).
    static constexpr std::uint8_t kPeriod[8] = {0, 8, 8, 24, 8, 40, 24, 56};  // lcm(d, 8)
    const std::size_t period = kPeriod[d];
    const std::size_t head = std::min(m, period);
    for (std::size_t i = 0; i < head; ++i) dst[i] = src[i];
    std::uint8_t* out = dst + head;
    std::uint8_t* stop = dst + m;
    while (out < stop) {
      std::memcpy(out, out - period, 8);
      out += 8;
    }
    return;
  }
  for (std::size_t i = 0; i < m; ++i) dst[i] = src[i];
}

// Copy `n` literal bytes; the caller has checked both ranges.
inline void copyLiterals(std::uint8_t* dst, const std::uint8_t* src, std::size_t n, const std::uint8_t* dst_end,
                         const std::uint8_t* src_end) {
  if (n <= 16 && dst_end - dst >= 16 && src_end - src >= 16) {
    std::memcpy(dst, src, 16);
    return;
  }
  std::memcpy(dst, src, n);
}

// ---------------------------------------------------------------------------------------------
// LZVN

enum class VnOp : std::uint8_t { sml_d, med_d, lrg_d, pre_d, sml_l, lrg_l, sml_m, lrg_m, nop, eos, udef };

constexpr std::array<VnOp, 256> makeVnTable() {
  std::array<VnOp, 256> t{};
  for (int i = 0; i < 256; ++i) {
    const int low = i & 7;
    VnOp op = VnOp::sml_d;
    if (i < 0x40) {
      if (low == 7) op = VnOp::lrg_d;
      else if (low == 6) op = i == 0x06 ? VnOp::eos : (i == 0x0e || i == 0x16) ? VnOp::nop : VnOp::udef;
    } else if ((i >= 0x70 && i < 0x80) || (i >= 0xd0 && i < 0xe0)) {
      op = VnOp::udef;
    } else if (i >= 0xa0 && i < 0xc0) {
      op = VnOp::med_d;
    } else if (i == 0xe0) {
      op = VnOp::lrg_l;
    } else if (i > 0xe0 && i < 0xf0) {
      op = VnOp::sml_l;
    } else if (i == 0xf0) {
      op = VnOp::lrg_m;
    } else if (i > 0xf0) {
      op = VnOp::sml_m;
    } else {
      op = low == 7 ? VnOp::lrg_d : low == 6 ? VnOp::pre_d : VnOp::sml_d;
    }
    t[static_cast<std::size_t>(i)] = op;
  }
  return t;
}
constexpr std::array<VnOp, 256> kVnOps = makeVnTable();

// Decodes LZVN from [src, src_end) into [dst, dst_end); `dst_begin` is where matches may reach back
// to, `base` is the input start used for offsets in messages. Returns the end of the output.
// Running past dst_end throws `overflow_code` (corrupt_input inside a block whose size is
// declared, payload_too_large for a bare stream into a caller's buffer).
std::uint8_t* lzvnDecodeRange(const std::uint8_t* base, const std::uint8_t* src, const std::uint8_t* src_end,
                              std::uint8_t* dst_begin, std::uint8_t* dst, std::uint8_t* dst_end, Code overflow_code) {
  std::size_t d_prev = 0;
  auto overflow = [&](const std::uint8_t* at) {
    if (overflow_code == Code::corrupt_input) corrupt("LZVN output exceeds the block's declared size", at - base);
    throw Error(overflow_code, "lzfse: LZVN output does not fit in the output buffer (" +
                                   std::to_string(dst_end - dst_begin) + " bytes) at byte offset " +
                                   std::to_string(at - base));
  };
  for (;;) {
    if (src >= src_end) corrupt("LZVN stream ends without its end-of-stream opcode", src - base);
    const std::uint8_t* op_at = src;
    const std::uint8_t opc = *src;
    std::size_t lit = 0;
    std::size_t len = 0;
    std::size_t dist = d_prev;
    const std::size_t avail = static_cast<std::size_t>(src_end - src);
    switch (kVnOps[opc]) {
      case VnOp::sml_d:
        if (avail < 2) corrupt("truncated LZVN opcode", src - base);
        lit = opc >> 6;
        len = ((opc >> 3) & 7) + 3;
        dist = (static_cast<std::size_t>(opc & 7) << 8) | src[1];
        src += 2;
        break;
      case VnOp::med_d: {
        if (avail < 3) corrupt("truncated LZVN opcode", src - base);
        const std::size_t w = src[1] | (static_cast<std::size_t>(src[2]) << 8);
        lit = (opc >> 3) & 3;
        len = ((static_cast<std::size_t>(opc & 7) << 2) | (w & 3)) + 3;
        dist = w >> 2;
        src += 3;
        break;
      }
      case VnOp::lrg_d:
        if (avail < 3) corrupt("truncated LZVN opcode", src - base);
        lit = opc >> 6;
        len = ((opc >> 3) & 7) + 3;
        dist = src[1] | (static_cast<std::size_t>(src[2]) << 8);
        src += 3;
        break;
      case VnOp::pre_d:
        lit = opc >> 6;
        len = ((opc >> 3) & 7) + 3;
        src += 1;
        break;
      case VnOp::sml_l:
        lit = opc & 15;
        src += 1;
        break;
      case VnOp::lrg_l:
        if (avail < 2) corrupt("truncated LZVN opcode", src - base);
        lit = static_cast<std::size_t>(src[1]) + 16;
        src += 2;
        break;
      case VnOp::sml_m:
        len = opc & 15;
        src += 1;
        break;
      case VnOp::lrg_m:
        if (avail < 2) corrupt("truncated LZVN opcode", src - base);
        len = static_cast<std::size_t>(src[1]) + 16;
        src += 2;
        break;
      case VnOp::nop:
        src += 1;
        continue;
      case VnOp::eos:
        // The encoder pads the opcode with 7 zero bytes; they carry nothing.
        return dst;
      case VnOp::udef:
        corrupt("undefined LZVN opcode", src - base);
    }
    if (lit != 0) {
      if (static_cast<std::size_t>(src_end - src) < lit) corrupt("LZVN literal run past the end of the input", op_at - base);
      if (static_cast<std::size_t>(dst_end - dst) < lit) overflow(op_at);
      copyLiterals(dst, src, lit, dst_end, src_end);
      src += lit;
      dst += lit;
    }
    if (len != 0) {
      if (dist == 0 || dist > static_cast<std::size_t>(dst - dst_begin)) {
        corrupt("LZVN match distance reaches before the start of the output", op_at - base);
      }
      if (static_cast<std::size_t>(dst_end - dst) < len) overflow(op_at);
      copyMatch(dst, dist, len, dst_end);
      dst += len;
      d_prev = dist;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// FSE

// Backward bit reader over [start, end): bits are pulled from the top of `accum`, bytes are
// refilled from below. Mirrors the reference's 64-bit stream.
struct BitReader {
  std::uint64_t accum = 0;
  int nbits = 0;
  const std::uint8_t* pos = nullptr;
  const std::uint8_t* start = nullptr;
  const std::uint8_t* base = nullptr;  // input start, for messages

  // `final_bits` in [-7, 0] is the encoder's final bit count (the header's literal_bits/lmd_bits).
  // The reference encoder does not pad its streams: the first refills and the last ones may read
  // bytes just before the stream (header or literal bytes), whose bits a valid stream never
  // consumes. So `s` is the start of the block, not of this stream.
  void init(const std::uint8_t* b, const std::uint8_t* s, const std::uint8_t* end, int final_bits) {
    base = b;
    start = s;
    if (final_bits < -7 || final_bits > 0) corrupt("FSE stream bit count out of range", s - b);
    if (final_bits != 0) {
      if (end - s < 8) corrupt("FSE stream shorter than 8 bytes", s - b);
      pos = end - 8;
      accum = loadU64(pos);
      nbits = 64 + final_bits;
    } else {
      if (end - s < 7) corrupt("FSE stream shorter than 7 bytes", s - b);
      pos = end - 7;
      accum = 0;
      std::memcpy(&accum, pos, 7);
      nbits = 56;
    }
    if ((accum >> nbits) != 0) corrupt("FSE stream has stray bits above its final bit count", (end - 1) - b);
  }

  // Bring nbits back to [56, 63].
  inline void refill() {
    const int add = (63 - nbits) & ~7;
    if (add == 0) return;
    const int nbytes = add >> 3;
    if (pos - start < nbytes) corrupt("FSE stream read past its start", pos - base);
    pos -= nbytes;
    const std::uint64_t incoming = loadU64(pos);  // pos + 8 <= old pos + 7 <= end
    accum = (accum << add) | (incoming & ((std::uint64_t{1} << add) - 1));  // stale top bits shift out
    nbits += add;
  }

  // Consumed bits are left above nbits (never read again) instead of being cleared, which keeps
  // accum constant between refills and shortens the dependency chain of the decode loops.
  inline std::uint32_t pull(int n) {
    nbits -= n;
    return static_cast<std::uint32_t>((accum >> nbits) & ((std::uint64_t{1} << n) - 1));
  }
};

struct LiteralEntry {
  std::int8_t k;
  std::uint8_t symbol;
  std::int16_t delta;
};

struct ValueEntry {
  std::uint8_t total_bits;
  std::uint8_t value_bits;
  std::int16_t delta;
  std::int32_t vbase;
};

// For a symbol of frequency f (nstates a power of two, f <= nstates): the number of state bits
// for its first j0 states is k, for the rest k - 1.
inline int fseShift(int f, int nstates) { return __builtin_clz(static_cast<unsigned>(f)) - __builtin_clz(static_cast<unsigned>(nstates)); }

// Checks that the table's frequencies sum to exactly nstates, so every state has an entry and
// every next state lands in [0, nstates).
void checkFreq(const std::uint16_t* freq, int nsymbols, int nstates, const char* what, std::size_t offset) {
  int sum = 0;
  for (int i = 0; i < nsymbols; ++i) sum += freq[i];
  if (sum != nstates) {
    corrupt((std::string(what) + " frequency table sums to " + std::to_string(sum) + ", not " +
             std::to_string(nstates)).c_str(),
            offset);
  }
}

void buildLiteralTable(const std::uint16_t* freq, LiteralEntry* table) {
  constexpr int n = kLiteralStates;
  for (int s = 0; s < kLiteralSymbols; ++s) {
    const int f = freq[s];
    if (f == 0) continue;
    const int k = fseShift(f, n);
    const int j0 = ((2 * n) >> k) - f;
    for (int j = 0; j < f; ++j) {
      LiteralEntry e;
      e.symbol = static_cast<std::uint8_t>(s);
      if (j < j0) {
        e.k = static_cast<std::int8_t>(k);
        e.delta = static_cast<std::int16_t>(((f + j) << k) - n);
      } else {
        e.k = static_cast<std::int8_t>(k - 1);
        e.delta = static_cast<std::int16_t>((j - j0) << (k - 1));
      }
      *table++ = e;
    }
  }
}

void buildValueTable(const std::uint16_t* freq, int nsymbols, int n, const std::uint8_t* vbits,
                     const std::int32_t* vbase, ValueEntry* table) {
  for (int s = 0; s < nsymbols; ++s) {
    const int f = freq[s];
    if (f == 0) continue;
    const int k = fseShift(f, n);
    const int j0 = ((2 * n) >> k) - f;
    for (int j = 0; j < f; ++j) {
      ValueEntry e;
      e.value_bits = vbits[s];
      e.vbase = vbase[s];
      if (j < j0) {
        e.total_bits = static_cast<std::uint8_t>(k + vbits[s]);
        e.delta = static_cast<std::int16_t>(((f + j) << k) - n);
      } else {
        e.total_bits = static_cast<std::uint8_t>(k - 1 + vbits[s]);
        e.delta = static_cast<std::int16_t>((j - j0) << (k - 1));
      }
      *table++ = e;
    }
  }
}

inline std::uint8_t decodeLiteral(std::uint32_t& state, const LiteralEntry* table, BitReader& in) {
  const LiteralEntry e = table[state];
  state = static_cast<std::uint32_t>(e.delta + static_cast<std::int32_t>(in.pull(e.k)));
  return e.symbol;
}

inline std::int32_t decodeValue(std::uint32_t& state, const ValueEntry* table, BitReader& in) {
  const ValueEntry e = table[state];
  const std::uint32_t bits = in.pull(e.total_bits);
  state = static_cast<std::uint32_t>(e.delta + static_cast<std::int32_t>(bits >> e.value_bits));
  return e.vbase + static_cast<std::int32_t>(bits & ((std::uint32_t{1} << e.value_bits) - 1));
}

// The fields of an LZFSE block header, v1 and v2 alike.
struct LzfseHeader {
  std::uint32_t n_raw = 0;
  std::uint32_t n_literals = 0;
  std::uint32_t n_matches = 0;
  std::uint32_t n_literal_payload = 0;
  std::uint32_t n_lmd_payload = 0;
  std::int32_t literal_bits = 0;
  std::int32_t lmd_bits = 0;
  std::uint32_t literal_state[4] = {};
  std::uint32_t l_state = 0;
  std::uint32_t m_state = 0;
  std::uint32_t d_state = 0;
  std::uint16_t freq[kFreqCount] = {};  // L, M, D, literal
  std::size_t header_size = 0;
};

// One variable-length frequency value of the v2 header (prefix code of 2, 3, 5, 8 or 14 bits).
inline int decodeFreqValue(std::uint32_t bits, int& nbits) {
  static constexpr std::int8_t kNbits[32] = {2, 3, 2, 5, 2, 3, 2, 8, 2, 3, 2, 5, 2, 3, 2, 14,
                                             2, 3, 2, 5, 2, 3, 2, 8, 2, 3, 2, 5, 2, 3, 2, 14};
  static constexpr std::int8_t kValue[32] = {0, 2, 1, 4, 0, 3, 1, -1, 0, 2, 1, 5, 0, 3, 1, -1,
                                             0, 2, 1, 6, 0, 3, 1, -1, 0, 2, 1, 7, 0, 3, 1, -1};
  const std::uint32_t b = bits & 31;
  nbits = kNbits[b];
  if (nbits == 8) return 8 + static_cast<int>((bits >> 4) & 0xf);
  if (nbits == 14) return 24 + static_cast<int>((bits >> 4) & 0x3ff);
  return kValue[b];
}

void parseV2(const std::uint8_t* base, const std::uint8_t* p, const std::uint8_t* end, LzfseHeader& h) {
  const std::size_t off = p - base;
  if (end - p < static_cast<std::ptrdiff_t>(kV2FixedHeaderSize)) corrupt("truncated bvx2 block header", off);
  h.n_raw = loadU32(p + 4);
  const std::uint64_t w0 = loadU64(p + 8);
  const std::uint64_t w1 = loadU64(p + 16);
  const std::uint64_t w2 = loadU64(p + 24);
  h.n_literals = static_cast<std::uint32_t>(w0 & 0xfffff);
  h.n_literal_payload = static_cast<std::uint32_t>((w0 >> 20) & 0xfffff);
  h.n_matches = static_cast<std::uint32_t>((w0 >> 40) & 0xfffff);
  h.literal_bits = static_cast<std::int32_t>((w0 >> 60) & 7) - 7;
  for (int i = 0; i < 4; ++i) h.literal_state[i] = static_cast<std::uint32_t>((w1 >> (10 * i)) & 0x3ff);
  h.n_lmd_payload = static_cast<std::uint32_t>((w1 >> 40) & 0xfffff);
  h.lmd_bits = static_cast<std::int32_t>((w1 >> 60) & 7) - 7;
  h.header_size = static_cast<std::uint32_t>(w2 & 0xffffffff);
  h.l_state = static_cast<std::uint32_t>((w2 >> 32) & 0x3ff);
  h.m_state = static_cast<std::uint32_t>((w2 >> 42) & 0x3ff);
  h.d_state = static_cast<std::uint32_t>((w2 >> 52) & 0x3ff);
  if (h.header_size < kV2FixedHeaderSize || h.header_size > static_cast<std::size_t>(end - p)) {
    corrupt("bvx2 header size out of range", off + 24);
  }
  const std::uint8_t* src = p + kV2FixedHeaderSize;
  const std::uint8_t* src_end = p + h.header_size;
  std::uint32_t accum = 0;
  int accum_nbits = 0;
  for (int i = 0; i < kFreqCount; ++i) {
    while (src < src_end && accum_nbits + 8 <= 32) {
      accum |= static_cast<std::uint32_t>(*src) << accum_nbits;
      accum_nbits += 8;
      ++src;
    }
    int nbits = 0;
    const int value = decodeFreqValue(accum, nbits);
    if (nbits > accum_nbits) corrupt("bvx2 frequency tables end early", src - base);
    h.freq[i] = static_cast<std::uint16_t>(value);
    accum >>= nbits;
    accum_nbits -= nbits;
  }
  if (accum_nbits >= 8 || src != src_end) corrupt("bvx2 frequency tables do not fill the header exactly", src - base);
}

void parseV1(const std::uint8_t* base, const std::uint8_t* p, const std::uint8_t* end, LzfseHeader& h) {
  const std::size_t off = p - base;
  if (end - p < static_cast<std::ptrdiff_t>(kV1HeaderSize)) corrupt("truncated bvx1 block header", off);
  auto u16 = [&](std::size_t at) { return static_cast<std::uint16_t>(p[at] | (p[at + 1] << 8)); };
  h.n_raw = loadU32(p + 4);
  const std::uint32_t n_payload = loadU32(p + 8);
  h.n_literals = loadU32(p + 12);
  h.n_matches = loadU32(p + 16);
  h.n_literal_payload = loadU32(p + 20);
  h.n_lmd_payload = loadU32(p + 24);
  h.literal_bits = static_cast<std::int32_t>(loadU32(p + 28));
  for (int i = 0; i < 4; ++i) h.literal_state[i] = u16(32 + 2 * i);
  h.lmd_bits = static_cast<std::int32_t>(loadU32(p + 40));
  h.l_state = u16(44);
  h.m_state = u16(46);
  h.d_state = u16(48);
  for (int i = 0; i < kFreqCount; ++i) h.freq[i] = u16(50 + 2 * static_cast<std::size_t>(i));
  h.header_size = kV1HeaderSize;
  if (static_cast<std::uint64_t>(h.n_literal_payload) + h.n_lmd_payload != n_payload) {
    corrupt("bvx1 payload size disagrees with its two parts", off + 8);
  }
}

// The distance of a block before its first coded D (the reference's D = -1): larger than any
// output, so the per-triple check refuses it.
constexpr std::size_t kNoDistance = ~std::size_t{0};

// Scratch space reused across the blocks of one call.
struct LzfseScratch {
  std::array<std::uint8_t, kLiteralsPerBlock + 64> literals;
  std::array<LiteralEntry, kLiteralStates> literal_table;
  std::array<ValueEntry, kLStates> l_table;
  std::array<ValueEntry, kMStates> m_table;
  std::array<ValueEntry, kDStates> d_table;
};

// Decodes the payload of an LZFSE block starting right after its header at `payload` into
// [dst, dst + h.n_raw). Returns the end of the payload.
const std::uint8_t* decodeLzfseBlock(const std::uint8_t* base, std::size_t block_off, const LzfseHeader& h,
                                     const std::uint8_t* payload, const std::uint8_t* in_end, std::uint8_t* dst_begin,
                                     std::uint8_t* dst, LzfseScratch& sc) {
  if (h.n_literals > static_cast<std::uint32_t>(kLiteralsPerBlock)) corrupt("LZFSE block has too many literals", block_off);
  for (int i = 0; i < 4; ++i) {
    if (h.literal_state[i] >= static_cast<std::uint32_t>(kLiteralStates)) corrupt("LZFSE literal state out of range", block_off);
  }
  if (h.l_state >= static_cast<std::uint32_t>(kLStates) || h.m_state >= static_cast<std::uint32_t>(kMStates) ||
      h.d_state >= static_cast<std::uint32_t>(kDStates)) {
    corrupt("LZFSE L/M/D state out of range", block_off);
  }
  const std::uint16_t* l_freq = h.freq;
  const std::uint16_t* m_freq = l_freq + kLSymbols;
  const std::uint16_t* d_freq = m_freq + kMSymbols;
  const std::uint16_t* lit_freq = d_freq + kDSymbols;
  if (static_cast<std::uint64_t>(h.n_literal_payload) + h.n_lmd_payload > static_cast<std::uint64_t>(in_end - payload)) {
    corrupt("LZFSE block payload runs past the end of the input", block_off);
  }
  const std::uint8_t* block_start = base + block_off;
  const std::uint8_t* lmd_start = payload + h.n_literal_payload;
  const std::uint8_t* lmd_end = lmd_start + h.n_lmd_payload;

  // Literals: four interleaved FSE states, one refill per four symbols.
  const std::size_t n_lit_decoded = (static_cast<std::size_t>(h.n_literals) + 3) & ~std::size_t{3};
  if (h.n_literals > 0) {
    checkFreq(lit_freq, kLiteralSymbols, kLiteralStates, "literal", block_off);
    buildLiteralTable(lit_freq, sc.literal_table.data());
    BitReader in;
    in.init(base, block_start, lmd_start, h.literal_bits);
    std::uint32_t s0 = h.literal_state[0], s1 = h.literal_state[1], s2 = h.literal_state[2], s3 = h.literal_state[3];
    const LiteralEntry* t = sc.literal_table.data();
    std::uint8_t* lit = sc.literals.data();
    for (std::size_t i = 0; i < n_lit_decoded; i += 4) {
      in.refill();
      lit[i + 0] = decodeLiteral(s0, t, in);
      lit[i + 1] = decodeLiteral(s1, t, in);
      lit[i + 2] = decodeLiteral(s2, t, in);
      lit[i + 3] = decodeLiteral(s3, t, in);
    }
  }

  // L, M, D triples.
  std::uint8_t* const block_end = dst + h.n_raw;
  const std::uint8_t* lit = sc.literals.data();
  const std::uint8_t* const lit_end = lit + h.n_literals;
  const std::uint8_t* const lit_buf_end = sc.literals.data() + sc.literals.size();
  if (h.n_matches > 0) {
    checkFreq(l_freq, kLSymbols, kLStates, "L", block_off);
    checkFreq(m_freq, kMSymbols, kMStates, "M", block_off);
    checkFreq(d_freq, kDSymbols, kDStates, "D", block_off);
    buildValueTable(l_freq, kLSymbols, kLStates, kLExtraBits, kBase.l, sc.l_table.data());
    buildValueTable(m_freq, kMSymbols, kMStates, kMExtraBits, kBase.m, sc.m_table.data());
    buildValueTable(d_freq, kDSymbols, kDStates, kBase.d_bits, kBase.d, sc.d_table.data());
    BitReader in;
    in.init(base, block_start, lmd_end, h.lmd_bits);
    std::uint32_t ls = h.l_state, ms = h.m_state, ds = h.d_state;
    // As in the reference, every block starts with no distance (its D = -1), a coded D of 0
    // repeats the previous one, and D is checked on every triple, M = 0 included: a stream whose
    // D is unset or reaches before the output start is refused even where no byte is copied.
    std::size_t d = kNoDistance;
    for (std::uint32_t i = 0; i < h.n_matches; ++i) {
      in.refill();  // 56+ bits; one triple needs at most 14 + 17 + 23
      const std::size_t l = static_cast<std::size_t>(decodeValue(ls, sc.l_table.data(), in));
      const std::size_t m = static_cast<std::size_t>(decodeValue(ms, sc.m_table.data(), in));
      const std::size_t new_d = static_cast<std::size_t>(decodeValue(ds, sc.d_table.data(), in));
      if (new_d != 0) d = new_d;
      if (static_cast<std::size_t>(lit_end - lit) < l) corrupt("LZFSE literal length exceeds the block's literals", in.pos - base);
      if (static_cast<std::size_t>(block_end - dst) < l + m) corrupt("LZFSE output exceeds the block's declared size", in.pos - base);
      if (d > static_cast<std::size_t>(dst - dst_begin) + l) {
        corrupt(d == kNoDistance ? "LZFSE block's first triple repeats a distance it does not have"
                                 : "LZFSE match distance reaches before the start of the output",
                in.pos - base);
      }
      copyLiterals(dst, lit, l, block_end, lit_buf_end);
      dst += l;
      lit += l;
      if (m != 0) {
        copyMatch(dst, d, m, block_end);
        dst += m;
      }
    }
  }
  if (dst != block_end) corrupt("LZFSE block decodes to fewer bytes than declared", block_off + 4);
  return lmd_end;
}

// Walks the block chain. With `out` == nullptr only sums the declared sizes (for sizing a vector).
std::size_t decodeStream(std::span<const std::uint8_t> in, std::uint8_t* out, std::size_t out_size, bool size_only) {
  const std::uint8_t* const base = in.data();
  const std::uint8_t* const end = base + in.size();
  const std::uint8_t* p = base;
  std::uint8_t* dst = out;
  std::size_t total = 0;
  std::unique_ptr<LzfseScratch> scratch;
  auto reserve = [&](std::uint32_t n_raw, const std::uint8_t* at) {
    if (out_size - total < n_raw) {
      throw Error(Code::payload_too_large, "lzfse: decoded data exceeds the output limit of " + std::to_string(out_size) +
                                               " bytes (block at byte offset " + std::to_string(at - base) + ")");
    }
  };
  for (;;) {
    const std::size_t off = p - base;
    if (end - p < 4) corrupt("stream ends without a bvx$ end-of-stream block", off);
    const std::uint32_t magic = loadU32(p);
    switch (magic) {
      case kMagicEnd:
        return total;
      case kMagicRaw: {
        if (end - p < 8) corrupt("truncated bvx- block header", off);
        const std::uint32_t n = loadU32(p + 4);
        if (static_cast<std::size_t>(end - p - 8) < n) corrupt("bvx- block payload runs past the end of the input", off);
        reserve(n, p);
        if (!size_only && n != 0) std::memcpy(dst + total, p + 8, n);
        total += n;
        p += 8 + static_cast<std::size_t>(n);
        break;
      }
      case kMagicLzvn: {
        if (end - p < 12) corrupt("truncated bvxn block header", off);
        const std::uint32_t n_raw = loadU32(p + 4);
        const std::uint32_t n_payload = loadU32(p + 8);
        if (static_cast<std::size_t>(end - p - 12) < n_payload) corrupt("bvxn block payload runs past the end of the input", off);
        reserve(n_raw, p);
        if (!size_only) {
          std::uint8_t* block = dst + total;
          std::uint8_t* got = lzvnDecodeRange(base, p + 12, p + 12 + n_payload, dst, block, block + n_raw, Code::corrupt_input);
          if (got != block + n_raw) corrupt("bvxn block decodes to fewer bytes than declared", off + 4);
        }
        total += n_raw;
        p += 12 + static_cast<std::size_t>(n_payload);
        break;
      }
      case kMagicV1:
      case kMagicV2: {
        LzfseHeader h;
        if (magic == kMagicV1) parseV1(base, p, end, h);
        else parseV2(base, p, end, h);
        reserve(h.n_raw, p);
        const std::uint8_t* payload = p + h.header_size;
        if (static_cast<std::uint64_t>(h.n_literal_payload) + h.n_lmd_payload > static_cast<std::uint64_t>(end - payload)) {
          corrupt("LZFSE block payload runs past the end of the input", off);
        }
        if (!size_only) {
          if (!scratch) scratch = std::make_unique_for_overwrite<LzfseScratch>();  // no need to zero 47 KB
          p = decodeLzfseBlock(base, off, h, payload, end, dst, dst + total, *scratch);
        } else {
          p = payload + h.n_literal_payload + h.n_lmd_payload;
        }
        total += h.n_raw;
        break;
      }
      default:
        corrupt("unknown block magic", off);
    }
  }
}

}  // namespace

std::size_t lzfseDecode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out) {
  return decodeStream(in, out.data(), out.size(), false);
}

std::size_t lzfseDecodedSize(std::span<const std::uint8_t> in, std::size_t max_out) {
  return decodeStream(in, nullptr, max_out, true);
}

std::vector<std::uint8_t> lzfseDecodeToVector(std::span<const std::uint8_t> in, std::size_t max_out) {
  // First pass: validate the block chain and sum the declared sizes against the cap, so the
  // allocation below is never larger than the caller allowed.
  const std::size_t size = decodeStream(in, nullptr, max_out, true);
  std::vector<std::uint8_t> out(size);
  const std::size_t got = decodeStream(in, out.data(), out.size(), false);
  out.resize(got);
  return out;
}

std::size_t lzvnDecode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out) {
  std::uint8_t* end = lzvnDecodeRange(in.data(), in.data(), in.data() + in.size(), out.data(), out.data(),
                                      out.data() + out.size(), Code::payload_too_large);
  return static_cast<std::size_t>(end - out.data());
}

}  // namespace okrobot::scan
