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

}  // namespace

std::vector<std::uint8_t> lzfseEncode(std::span<const std::uint8_t> in, LzfseEncoding encoding) {
  std::vector<std::uint8_t> out;
  out.reserve(in.size() + in.size() / 64 + 16);
  switch (encoding) {
    case LzfseEncoding::stored:
      encodeStored(in, out);
      break;
    case LzfseEncoding::lzvn:
    case LzfseEncoding::lzfse:
      throw Error(Code::not_implemented, "lzfse: this encoding is not implemented yet");
  }
  appendU32(out, kMagicEnd);
  return out;
}

}  // namespace okrobot::scan
