// libFuzzer target for the LZFSE/LZVN encoder: every input, in every encoding, must encode to a
// stream that the strict independent checker (tests/unit/engine/scan/lzfse_strict_check.h)
// accepts and that both the checker and our decoder turn back into the input. Any failure aborts.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <span>
#include <vector>

#include "engine/scan/lzfse.h"
#include "tests/unit/engine/scan/lzfse_strict_check.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> in(data, size);
  for (auto enc : {okrobot::scan::LzfseEncoding::lzfse, okrobot::scan::LzfseEncoding::lzvn,
                   okrobot::scan::LzfseEncoding::stored}) {
    const std::vector<std::uint8_t> packed = okrobot::scan::lzfseEncode(in, enc);
    const auto r = okrobot::scan::strict::checkStream(packed, size);
    if (!r.ok) {
      std::fprintf(stderr, "encoding %d: strict check failed: %s\n", static_cast<int>(enc), r.error.c_str());
      std::abort();
    }
    if (!std::equal(r.output.begin(), r.output.end(), in.begin(), in.end())) {
      std::fprintf(stderr, "encoding %d: checker's decode differs from the input\n", static_cast<int>(enc));
      std::abort();
    }
    std::vector<std::uint8_t> out(size);
    if (okrobot::scan::lzfseDecode(packed, out) != size ||
        !std::equal(out.begin(), out.end(), in.begin(), in.end())) {
      std::fprintf(stderr, "encoding %d: round trip through our decoder differs\n", static_cast<int>(enc));
      std::abort();
    }
  }
  return 0;
}
