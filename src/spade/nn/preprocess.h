// Image preprocessing for Depth Anything V2 and SPADE (SPEC.md §1 and §2).
#pragma once

#include <ATen/core/Tensor.h>

#include <array>

#include "spade/core/image.h"

namespace spade {

// ImageNet normalisation: x' = (x/255 − mean) / std per RGB channel.
struct ImageNormalization {
  std::array<double, 3> mean = {0.485, 0.456, 0.406};
  std::array<double, 3> std = {0.229, 0.224, 0.225};
};

enum class PreprocessMode {
  kOfficial,  // Depth Anything's infer_image: keep aspect, short side >= input_size, multiples of 14, bicubic
  kFixed,     // SPADE's evaluation path: normalise, then bilinear (align_corners false) to a fixed size
};

struct PreprocessOptions {
  PreprocessMode mode = PreprocessMode::kFixed;
  int official_input_size = 518;   // kOfficial: lower bound of both sides, pixels
  int multiple_of = 14;            // kOfficial: each side a multiple of the ViT patch
  ImageSize fixed_size{336, 448};  // kFixed: network input size (SPADE)
  ImageNormalization normalization;

  void Check() const;
};

// The network input size of the official path: scale = max(S/h, S/w); each side round-half-even to a multiple
// of 14, or rounded up when that falls below S. 608x968 → 518x826.
ImageSize OfficialNetworkSize(ImageSize image, int input_size, int multiple_of);

// The network input size for `image` under `options`.
ImageSize NetworkInputSize(ImageSize image, const PreprocessOptions& options);

// RGB 8-bit image → normalised float32 tensor [1, 3, h, w] on CPU.
//   kOfficial: x/255 in float64, bicubic resize (A = −0.75, half-pixel centres, replicated border) in float64,
//              normalise in float64, cast to float32 (the official code's order).
//   kFixed:    x/255 and normalisation in float32, then bilinear (align_corners false, no antialias) resize.
at::Tensor PreprocessImage(const ImageU8& image, const PreprocessOptions& options);

// Bilinear resize with align_corners = true of a [B, C, H, W] or [B, H, W] tensor to `size` (how network
// outputs are brought back to the image resolution).
at::Tensor ResizeAlignCorners(const at::Tensor& map, ImageSize size);

}  // namespace spade
