#pragma once
/// LZFSE / LZVN codec written for this project (format: ../shared/REFERENCE.md section 3).
/// Decoding is hardened: every table, state, distance and length is bound-checked, nothing is
/// allocated from an unchecked declared size, and every malformed input throws
/// Error(Code::corrupt_input) naming what was wrong and the byte offset.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace okrobot::scan {

/// Decode a full LZFSE stream (blocks `bvx-`, `bvx1`, `bvx2`, `bvxn`, ended by `bvx$`) into `out`.
/// Returns the exact number of bytes decoded. Throws Error(Code::corrupt_input) on malformed input
/// and Error(Code::payload_too_large) if the decoded data would not fit in `out`.
/// Thread-safe (no shared state).
std::size_t lzfseDecode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out);

/// Decode into a new vector that may grow up to `max_out` bytes (a hard cap, not a reservation).
std::vector<std::uint8_t> lzfseDecodeToVector(std::span<const std::uint8_t> in, std::size_t max_out);

/// Decode a bare LZVN stream (no block header; ends at the end-of-stream opcode) into `out`.
std::size_t lzvnDecode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out);

/// Block kind the encoder writes.
enum class LzfseEncoding {
  stored,  ///< `bvx-` uncompressed blocks
  lzvn,    ///< `bvxn` LZVN blocks
  lzfse,   ///< `bvx2` LZFSE blocks (what the Record3D app writes)
};

/// Encode `in` as a complete LZFSE stream (ending with `bvx$`). Any encoding must round-trip
/// through lzfseDecode. Thread-safe.
std::vector<std::uint8_t> lzfseEncode(std::span<const std::uint8_t> in,
                                      LzfseEncoding encoding = LzfseEncoding::lzvn);

}  // namespace okrobot::scan
