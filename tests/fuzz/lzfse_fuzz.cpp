// libFuzzer target for the LZFSE/LZVN decoder: any input must decode or throw okrobot::Error,
// never crash, hang or touch memory outside its buffers (built with ASan + UBSan).
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "engine/core/error.h"
#include "engine/scan/lzfse.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> in(data, size);
  // Fixed-size output so decoded sizes beyond it exercise the payload_too_large path.
  std::vector<std::uint8_t> out(1 << 18);
  try {
    okrobot::scan::lzfseDecode(in, out);
  } catch (const okrobot::Error&) {
  }
  try {
    (void)okrobot::scan::lzfseDecodeToVector(in, 1 << 18);
  } catch (const okrobot::Error&) {
  }
  std::vector<std::uint8_t> small(4096);
  try {
    okrobot::scan::lzvnDecode(in, small);
  } catch (const okrobot::Error&) {
  }
  return 0;
}
