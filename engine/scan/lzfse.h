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

/// Decode into a new vector of exactly the decoded size. The block sizes declared in the stream
/// are summed and checked against `max_out` (a hard cap, not a reservation) before anything is
/// allocated: Error(Code::payload_too_large) if they exceed it, Error(Code::corrupt_input) if
/// the stream is malformed.
std::vector<std::uint8_t> lzfseDecodeToVector(std::span<const std::uint8_t> in, std::size_t max_out);

/// The decoded size a stream declares: walks the block chain (checking every block header and
/// that each payload lies inside `in`) and sums the blocks' sizes, without decoding. Throws
/// Error(Code::payload_too_large) if the sum exceeds `max_out`, Error(Code::corrupt_input) if
/// the chain is malformed. Lets a caller size its own buffer for lzfseDecode.
std::size_t lzfseDecodedSize(std::span<const std::uint8_t> in, std::size_t max_out);

/// Decode a bare LZVN stream (no block header; ends at the end-of-stream opcode) into `out`.
/// Returns the number of bytes decoded; Error(Code::payload_too_large) if they would not fit,
/// Error(Code::corrupt_input) on malformed input (including a missing end-of-stream opcode).
std::size_t lzvnDecode(std::span<const std::uint8_t> in, std::span<std::uint8_t> out);

/// Block kind the encoder writes.
enum class LzfseEncoding {
  stored,  ///< `bvx-` uncompressed blocks (up to 1 GiB each)
  lzvn,    ///< `bvxn` LZVN blocks of up to 1 MiB input, each self-contained
  lzfse,   ///< `bvx2` LZFSE blocks (what the Record3D app writes): at most 10000 matches and
           ///< 40000 literals per block as in the reference; matches may reach into earlier blocks
};

/// Encode `in` as a complete LZFSE stream (ending with `bvx$`). Any encoding round-trips
/// through lzfseDecode. A compressed block that would be larger than its input is written as a
/// `bvx-` block instead, so the output never exceeds the input by more than ~8 bytes per block.
/// Empty input gives the 4-byte stream `bvx$`. Thread-safe (no shared state).
std::vector<std::uint8_t> lzfseEncode(std::span<const std::uint8_t> in,
                                      LzfseEncoding encoding = LzfseEncoding::lzvn);

}  // namespace okrobot::scan
