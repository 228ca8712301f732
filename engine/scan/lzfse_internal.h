#pragma once
// Internal constants and helpers of the LZFSE/LZVN codec (not part of the public API).
// Format facts: ../shared/REFERENCE.md section 3.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "engine/core/error.h"

namespace okrobot::scan::lzfse_detail {

// Block magics, little-endian u32 of the 4 ASCII bytes.
inline constexpr std::uint32_t kMagicEnd = 0x24787662;         // "bvx$"
inline constexpr std::uint32_t kMagicRaw = 0x2d787662;         // "bvx-"
inline constexpr std::uint32_t kMagicV1 = 0x31787662;          // "bvx1"
inline constexpr std::uint32_t kMagicV2 = 0x32787662;          // "bvx2"
inline constexpr std::uint32_t kMagicLzvn = 0x6e787662;        // "bvxn"

inline constexpr int kLSymbols = 20;
inline constexpr int kMSymbols = 20;
inline constexpr int kDSymbols = 64;
inline constexpr int kLiteralSymbols = 256;
inline constexpr int kLStates = 64;
inline constexpr int kMStates = 64;
inline constexpr int kDStates = 256;
inline constexpr int kLiteralStates = 1024;
inline constexpr int kMatchesPerBlock = 10000;
inline constexpr int kLiteralsPerBlock = 4 * kMatchesPerBlock;
inline constexpr std::uint32_t kMaxLValue = 315;
inline constexpr std::uint32_t kMaxMValue = 2359;
inline constexpr std::uint32_t kMaxDValue = 262139;

// Size of the uncompressed v1 header as laid out by the reference (770 bytes of fields + 2 pad).
inline constexpr std::size_t kV1HeaderSize = 772;
// Fixed part of the v2 header: magic, n_raw_bytes, three packed u64 words.
inline constexpr std::size_t kV2FixedHeaderSize = 32;
// Total number of frequency entries (L, M, D, literal tables back to back).
inline constexpr int kFreqCount = kLSymbols + kMSymbols + kDSymbols + kLiteralSymbols;

inline constexpr std::uint8_t kLExtraBits[kLSymbols] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                                                        0, 0, 0, 0, 0, 0, 2, 3, 5, 8};
inline constexpr std::uint8_t kMExtraBits[kMSymbols] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                                                        0, 0, 0, 0, 0, 0, 3, 5, 8, 11};

// D symbols 0-3 carry no extra bits; afterwards every group of four adds one bit.
constexpr std::uint8_t dExtraBits(int symbol) { return symbol < 4 ? 0 : static_cast<std::uint8_t>((symbol - 4) / 4 + 1); }

// Base values follow from the extra-bit counts: base[i+1] = base[i] + 2^extra[i].
struct BaseTables {
  std::int32_t l[kLSymbols]{};
  std::int32_t m[kMSymbols]{};
  std::int32_t d[kDSymbols]{};
  std::uint8_t d_bits[kDSymbols]{};
};

constexpr BaseTables makeBaseTables() {
  BaseTables t{};
  for (int i = 1; i < kLSymbols; ++i) t.l[i] = t.l[i - 1] + (1 << kLExtraBits[i - 1]);
  for (int i = 1; i < kMSymbols; ++i) t.m[i] = t.m[i - 1] + (1 << kMExtraBits[i - 1]);
  for (int i = 0; i < kDSymbols; ++i) t.d_bits[i] = dExtraBits(i);
  for (int i = 1; i < kDSymbols; ++i) t.d[i] = t.d[i - 1] + (1 << t.d_bits[i - 1]);
  return t;
}
inline constexpr BaseTables kBase = makeBaseTables();
static_assert(kBase.l[kLSymbols - 1] + (1 << kLExtraBits[kLSymbols - 1]) - 1 == static_cast<int>(kMaxLValue));
static_assert(kBase.m[kMSymbols - 1] + (1 << kMExtraBits[kMSymbols - 1]) - 1 == static_cast<int>(kMaxMValue));
static_assert(kBase.d[kDSymbols - 1] + (1 << kBase.d_bits[kDSymbols - 1]) - 1 == static_cast<int>(kMaxDValue));

inline std::uint32_t loadU32(const std::uint8_t* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return v;  // the project targets little-endian hosts only (x86-64, arm64)
}
inline std::uint64_t loadU64(const std::uint8_t* p) {
  std::uint64_t v;
  std::memcpy(&v, p, 8);
  return v;
}
inline void storeU32(std::uint8_t* p, std::uint32_t v) { std::memcpy(p, &v, 4); }
inline void storeU64(std::uint8_t* p, std::uint64_t v) { std::memcpy(p, &v, 8); }

// The one way a decoder reports a malformed stream.
[[noreturn]] inline void corrupt(const char* what, std::size_t offset) {
  throw Error(Code::corrupt_input, std::string("lzfse: ") + what + " at byte offset " + std::to_string(offset));
}

}  // namespace okrobot::scan::lzfse_detail
