// PNG through libpng, OpenEXR through the OpenEXR library: the only two image formats okrobot
// reads or writes besides JPEG.
#include "engine/scan/image_codec.h"

#include <Iex.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <png.h>

#include <algorithm>
#include <cmath>
#include <csetjmp>
#include <cstring>

#include "engine/core/error.h"

namespace okrobot::scan {

namespace {

struct PngSink {
  std::vector<std::uint8_t>* out;
};

void pngWrite(png_structp png, png_bytep data, png_size_t n) {
  auto* sink = static_cast<PngSink*>(png_get_io_ptr(png));
  sink->out->insert(sink->out->end(), data, data + n);
}

void pngFlush(png_structp) {}

// libpng reports errors by longjmp; this function holds no object with a destructor between the
// setjmp and the libpng calls, so the jump skips nothing. Returns false if libpng failed.
bool writePng(std::vector<std::uint8_t>& out, const std::uint8_t* pixels, int width, int height,
              PngPixels layout, std::size_t stride) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  if (png == nullptr) return false;
  png_infop info = png_create_info_struct(png);
  if (info == nullptr) {
    png_destroy_write_struct(&png, nullptr);
    return false;
  }
  PngSink sink{&out};
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_set_write_fn(png, &sink, pngWrite, pngFlush);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8,
               layout == PngPixels::gray ? PNG_COLOR_TYPE_GRAY : PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 3);  // depth previews and grids: speed over the last few bytes
  png_write_info(png, info);
  for (int y = 0; y < height; ++y) {
    png_write_row(png, const_cast<png_bytep>(pixels + static_cast<std::size_t>(y) * stride));
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

// An OpenEXR input stream over bytes already in memory.
class MemoryStream : public Imf::IStream {
 public:
  explicit MemoryStream(std::span<const std::uint8_t> bytes) : Imf::IStream("memory"), bytes_(bytes) {}

  bool read(char c[], int n) override {
    if (n < 0 || static_cast<std::uint64_t>(n) > bytes_.size() - pos_)
      throw Iex::InputExc("unexpected end of file");
    std::memcpy(c, bytes_.data() + pos_, static_cast<std::size_t>(n));
    pos_ += static_cast<std::uint64_t>(n);
    return pos_ < bytes_.size();
  }
  std::uint64_t tellg() override { return pos_; }
  void seekg(std::uint64_t pos) override {
    if (pos > bytes_.size()) throw Iex::InputExc("seek past the end of file");
    pos_ = pos;
  }

 private:
  std::span<const std::uint8_t> bytes_;
  std::uint64_t pos_ = 0;
};

// Turbo as a polynomial in x in [0, 1]: coefficients of 1, x, ..., x^5 per channel, as
// published by Google with the map (Mikhailov, Du; 2019).
constexpr double kTurbo[3][6] = {
    {0.13572138, 4.61539260, -42.66032258, 132.13108234, -152.94239396, 59.28637943},
    {0.09140261, 2.19418839, 4.84296658, -14.18503333, 4.27729857, 2.82956604},
    {0.10667330, 12.64194608, -60.58204836, 110.36276771, -89.90310912, 27.34824973},
};

std::array<std::array<std::uint8_t, 3>, 256> makeTurboTable() {
  std::array<std::array<std::uint8_t, 3>, 256> table{};
  for (int level = 0; level < 256; ++level) {
    const double x = level / 255.0;
    for (int c = 0; c < 3; ++c) {
      double v = 0;
      for (int k = 5; k >= 0; --k) v = v * x + kTurbo[c][k];  // Horner
      table[static_cast<std::size_t>(level)][static_cast<std::size_t>(c)] =
          static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
    }
  }
  return table;
}

}  // namespace

std::array<std::uint8_t, 3> turboRgb(std::uint8_t level) {
  static const std::array<std::array<std::uint8_t, 3>, 256> table = makeTurboTable();
  return table[level];
}

std::vector<std::uint8_t> encodePng(std::span<const std::uint8_t> pixels, int width, int height,
                                    PngPixels layout, std::size_t stride) {
  const std::size_t channels = layout == PngPixels::gray ? 1 : 3;
  if (width <= 0 || height <= 0) {
    throw Error(Code::invalid_argument,
                "PNG size must be positive, got " + std::to_string(width) + "x" + std::to_string(height));
  }
  const std::size_t row = static_cast<std::size_t>(width) * channels;
  if (stride == 0) stride = row;
  if (stride < row || pixels.size() < stride * static_cast<std::size_t>(height - 1) + row) {
    throw Error(Code::invalid_argument, "PNG pixel buffer of " + std::to_string(pixels.size()) +
                                            " bytes is too small for " + std::to_string(width) + "x" +
                                            std::to_string(height));
  }
  std::vector<std::uint8_t> out;
  out.reserve(row * static_cast<std::size_t>(height) / 4 + 256);
  if (!writePng(out, pixels.data(), width, height, layout, stride))
    throw Error(Code::internal, "libpng failed to encode an image");
  return out;
}

ExrChannel decodeExrChannel(std::span<const std::uint8_t> bytes, const std::string& channel,
                            const std::string& entry, std::size_t max_pixels) {
  ExrChannel result;
  try {
    MemoryStream stream(bytes);
    Imf::InputFile file(stream, 0);  // 0: decode on the calling thread (callers run in pools)
    const Imath::Box2i window = file.header().dataWindow();
    const std::int64_t w = static_cast<std::int64_t>(window.max.x) - window.min.x + 1;
    const std::int64_t h = static_cast<std::int64_t>(window.max.y) - window.min.y + 1;
    if (w <= 0 || h <= 0 || static_cast<std::uint64_t>(w) * static_cast<std::uint64_t>(h) > max_pixels) {
      throw Error(Code::corrupt_input,
                  entry + ": EXR data window " + std::to_string(w) + "x" + std::to_string(h) +
                      " is empty or larger than " + std::to_string(max_pixels) + " pixels",
                  entry);
    }
    if (file.header().channels().findChannel(channel) == nullptr) {
      throw Error(Code::corrupt_input, entry + ": EXR has no channel " + channel, entry);
    }
    result.width = static_cast<int>(w);
    result.height = static_cast<int>(h);
    result.values.assign(static_cast<std::size_t>(w * h), 0.0f);
    Imf::FrameBuffer fb;
    fb.insert(channel, Imf::Slice::Make(Imf::FLOAT, result.values.data(), window, sizeof(float),
                                        sizeof(float) * static_cast<std::size_t>(w)));
    file.setFrameBuffer(fb);
    file.readPixels(window.min.y, window.max.y);
  } catch (const Error&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& ex) {  // Iex::BaseExc derives from std::exception
    throw Error(Code::corrupt_input, entry + ": OpenEXR decode failed: " + ex.what(), entry);
  }
  return result;
}

}  // namespace okrobot::scan
