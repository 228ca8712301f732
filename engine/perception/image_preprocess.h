#pragma once
/// Image preprocessing as Hugging Face's (slow, PIL-based) image processors do it, in plain C++ so
/// it is testable without LibTorch: resize with PIL's filters, centre crop, rescale, normalise,
/// pad, channels first. Every value comes from preprocess.json (ModelFiles), none is built in.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace okrobot::perception {

/// PIL's resampling filters (Image.resize), antialiased: when shrinking, the kernel is widened by
/// the scale factor.
enum class ResampleFilter {
  bilinear,  ///< PIL BILINEAR (2): triangle, support 1
  bicubic,   ///< PIL BICUBIC (3): cubic convolution a = -0.5, support 2
};

/// "bilinear" | "bicubic" -> the filter; throws Error(Code::invalid_config, field
/// perception.model_dir) for another name.
ResampleFilter resampleFilterNamed(const std::string& name);

/// Resize 8-bit interleaved RGB `w` x `h` to `out_w` x `out_h` exactly as PIL's Image.resize does
/// for 8-bit images (reducing_gap None): separable, horizontal pass first, coefficients in 22-bit
/// fixed point, each pass rounded and clipped to 8 bits. A pass whose size does not change is
/// skipped. Sizes must be >= 1.
std::vector<std::uint8_t> resizeRgb8(const std::uint8_t* rgb, int w, int h, int out_w, int out_h,
                                     ResampleFilter filter);

/// One model's image preprocessing (a `preprocess.json` "image" object).
struct ImagePreprocessing {
  /// Resize to exactly resize_width x resize_height (aspect not kept; OWL-ViT, CLIP after crop) ...
  int resize_width = 0, resize_height = 0;
  /// ... or, when longest_edge > 0, so that the longer side is longest_edge, aspect kept, each side
  /// int(side * scale + 0.5) (SAM).
  int longest_edge = 0;
  ResampleFilter filter = ResampleFilter::bicubic;  ///< PIL filter of the resize
  int crop_width = 0, crop_height = 0;  ///< centre crop after resizing; 0 = none
  double rescale_factor = 1.0;          ///< pixel values are multiplied by this (1/255), 1 = none
  std::array<double, 3> mean{0, 0, 0};  ///< per channel, subtracted after rescaling
  std::array<double, 3> std{1, 1, 1};   ///< per channel, divided by after subtracting the mean
  int pad_width = 0, pad_height = 0;    ///< zero padding at the right and bottom after normalising; 0 = none
};

/// A preprocessed image: float32, channels first (3 x height x width), and where the original
/// image lies in it.
struct PixelValues {
  std::vector<float> chw;  ///< 3 * height * width values, channel planes R, G, B
  int width = 0, height = 0;                  ///< of the tensor (after crop and padding)
  int content_width = 0, content_height = 0;  ///< the resized image inside it (before padding)
  double scale_x = 1, scale_y = 1;            ///< resized / original size, per axis
};

/// Resize, crop, rescale, normalise and pad `rgb` (interleaved 8-bit, w x h) as `p` says. Throws
/// Error(Code::invalid_argument) for an empty image.
PixelValues preprocessImage(const std::uint8_t* rgb, int w, int h, const ImagePreprocessing& p);

}  // namespace okrobot::perception
