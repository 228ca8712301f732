#include "engine/perception/image_preprocess.h"

#include <algorithm>
#include <cmath>

#include "engine/core/error.h"

namespace okrobot::perception {

namespace {

constexpr int kPrecisionBits = 32 - 8 - 2;  // PIL's fixed point for 8-bit images

double bilinearKernel(double x) {
  x = std::abs(x);
  return x < 1.0 ? 1.0 - x : 0.0;
}

double bicubicKernel(double x) {
  constexpr double a = -0.5;
  x = std::abs(x);
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0;
  if (x < 2.0) return (((x - 5.0) * x + 8.0) * x - 4.0) * a;
  return 0.0;
}

// The taps of one output pixel along one axis: first input index and fixed-point weights.
struct Taps {
  int first = 0;
  std::vector<std::int32_t> weights;
};

std::vector<Taps> coefficients(int in_size, int out_size, ResampleFilter filter) {
  const double support_1 = filter == ResampleFilter::bicubic ? 2.0 : 1.0;
  const double scale = static_cast<double>(in_size) / out_size;
  const double filterscale = std::max(scale, 1.0);
  const double support = support_1 * filterscale;
  std::vector<Taps> taps(static_cast<std::size_t>(out_size));
  for (int xx = 0; xx < out_size; ++xx) {
    const double center = (xx + 0.5) * scale;
    const double ss = 1.0 / filterscale;
    // Truncation toward zero, then clamping, as PIL does.
    const int xmin = std::max(0, static_cast<int>(center - support + 0.5));
    const int xmax = std::min(in_size, static_cast<int>(center + support + 0.5));
    std::vector<double> k;
    double sum = 0.0;
    for (int x = xmin; x < xmax; ++x) {
      const double arg = (x - center + 0.5) * ss;
      const double w = filter == ResampleFilter::bicubic ? bicubicKernel(arg) : bilinearKernel(arg);
      k.push_back(w);
      sum += w;
    }
    Taps& t = taps[static_cast<std::size_t>(xx)];
    t.first = xmin;
    for (double w : k) {
      const double n = sum != 0.0 ? w / sum : w;
      const double fixed = n * (1 << kPrecisionBits);
      t.weights.push_back(static_cast<std::int32_t>(n < 0 ? fixed - 0.5 : fixed + 0.5));
    }
  }
  return taps;
}

std::uint8_t clip8(std::int64_t acc) {
  const std::int64_t v = acc >> kPrecisionBits;  // arithmetic shift (floor), as PIL's table lookup
  return static_cast<std::uint8_t>(std::clamp<std::int64_t>(v, 0, 255));
}

}  // namespace

ResampleFilter resampleFilterNamed(const std::string& name) {
  if (name == "bicubic") return ResampleFilter::bicubic;
  if (name == "bilinear") return ResampleFilter::bilinear;
  throw Error(Code::invalid_config, "preprocess.json: resample filter '" + name + "' is not bilinear or bicubic",
              "perception.model_dir");
}

std::vector<std::uint8_t> resizeRgb8(const std::uint8_t* rgb, int w, int h, int out_w, int out_h,
                                     ResampleFilter filter) {
  std::vector<std::uint8_t> cur(rgb, rgb + static_cast<std::size_t>(w) * h * 3);
  int cw = w;
  if (out_w != w) {
    const auto taps = coefficients(w, out_w, filter);
    std::vector<std::uint8_t> next(static_cast<std::size_t>(out_w) * h * 3);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < out_w; ++x) {
        const Taps& t = taps[static_cast<std::size_t>(x)];
        for (int c = 0; c < 3; ++c) {
          std::int64_t acc = 1 << (kPrecisionBits - 1);
          for (std::size_t k = 0; k < t.weights.size(); ++k)
            acc += static_cast<std::int64_t>(cur[(static_cast<std::size_t>(y) * cw + t.first + k) * 3 + c]) * t.weights[k];
          next[(static_cast<std::size_t>(y) * out_w + x) * 3 + c] = clip8(acc);
        }
      }
    cur = std::move(next);
    cw = out_w;
  }
  if (out_h != h) {
    const auto taps = coefficients(h, out_h, filter);
    std::vector<std::uint8_t> next(static_cast<std::size_t>(cw) * out_h * 3);
    for (int y = 0; y < out_h; ++y) {
      const Taps& t = taps[static_cast<std::size_t>(y)];
      for (int x = 0; x < cw; ++x)
        for (int c = 0; c < 3; ++c) {
          std::int64_t acc = 1 << (kPrecisionBits - 1);
          for (std::size_t k = 0; k < t.weights.size(); ++k)
            acc += static_cast<std::int64_t>(cur[((t.first + k) * cw + x) * 3 + c]) * t.weights[k];
          next[(static_cast<std::size_t>(y) * cw + x) * 3 + c] = clip8(acc);
        }
    }
    cur = std::move(next);
  }
  return cur;
}

PixelValues preprocessImage(const std::uint8_t* rgb, int w, int h, const ImagePreprocessing& p) {
  if (!rgb || w <= 0 || h <= 0) throw Error(Code::invalid_argument, "preprocessing needs a non-empty RGB image");
  int rw = w, rh = h;
  if (p.longest_edge > 0) {
    const double scale = static_cast<double>(p.longest_edge) / std::max(w, h);
    rw = static_cast<int>(w * scale + 0.5);
    rh = static_cast<int>(h * scale + 0.5);
  } else if (p.resize_width > 0 && p.resize_height > 0) {
    rw = p.resize_width;
    rh = p.resize_height;
  }
  std::vector<std::uint8_t> resized =
      (rw == w && rh == h) ? std::vector<std::uint8_t>(rgb, rgb + static_cast<std::size_t>(w) * h * 3)
                           : resizeRgb8(rgb, w, h, rw, rh, p.filter);
  PixelValues out;
  out.scale_x = static_cast<double>(rw) / w;
  out.scale_y = static_cast<double>(rh) / h;
  int x0 = 0, y0 = 0, cw = rw, ch = rh;
  if (p.crop_width > 0 && p.crop_height > 0) {
    // Hugging Face's centre crop: top-left at ((size - crop) / 2) rounded down; a crop larger than
    // the image is refused when preprocess.json is read.
    cw = std::min(p.crop_width, rw);
    ch = std::min(p.crop_height, rh);
    x0 = (rw - cw) / 2;
    y0 = (rh - ch) / 2;
  }
  out.content_width = cw;
  out.content_height = ch;
  out.width = std::max(cw, p.pad_width);
  out.height = std::max(ch, p.pad_height);
  out.chw.assign(static_cast<std::size_t>(3) * out.width * out.height, 0.0f);
  const std::size_t plane = static_cast<std::size_t>(out.width) * out.height;
  for (int c = 0; c < 3; ++c) {
    const double mean = p.mean[c], inv_std = 1.0 / p.std[c];
    for (int y = 0; y < ch; ++y)
      for (int x = 0; x < cw; ++x) {
        const double v = resized[(static_cast<std::size_t>(y + y0) * rw + (x + x0)) * 3 + c] * p.rescale_factor;
        out.chw[c * plane + static_cast<std::size_t>(y) * out.width + x] = static_cast<float>((v - mean) * inv_std);
      }
  }
  return out;
}

}  // namespace okrobot::perception
