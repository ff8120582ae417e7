// Torch-free options of the image preprocessing for Depth Anything V2 and SPADE (SPEC.md §1 and §2); the
// tensor code is in preprocess.h.
#pragma once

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
  // kOfficial: the longer side at most this times official_input_size. The aspect-kept resize makes an 8x2000
  // image 518x129500 (85 000 patches: attention over them needs terabytes); such an image is refused instead.
  int official_max_side_factor = 8;
  ImageSize fixed_size{336, 448};  // kFixed: network input size (SPADE), at most kMaxFixedPixels
  ImageNormalization normalization;
  // 2048x2048, 28x SPADE's 336x448 area: the ViT's attention at that size already needs ~10 GB; larger sizes
  // are mistakes, refused before anything is allocated.
  static constexpr long long kMaxFixedPixels = 2048LL * 2048;
  // The largest official_input_size: the largest multiple of 14 whose square fits kMaxFixedPixels (a square image
  // enters at 2044x2044); other aspects are checked on the size they give (NetworkInputSize).
  static constexpr int kMaxOfficialInputSize = 2044;
  static_assert(2044LL * 2044 <= kMaxFixedPixels && 2058LL * 2058 > kMaxFixedPixels, "next multiple of 14 too big");

  void Check() const;
};

// Throws unless `size` is positive and at most PreprocessOptions::kMaxFixedPixels; `what` names the option.
void CheckNetworkSize(ImageSize size, const char* what);

// The network input size of the official path: scale = max(S/h, S/w); each side round-half-even to a multiple
// of 14, or rounded up when that falls below S. 608x968 → 518x826.
ImageSize OfficialNetworkSize(ImageSize image, int input_size, int multiple_of);

// The network input size for `image` under `options`; throws when the official path's size would exceed
// official_max_side_factor · official_input_size on its longer side (an extreme aspect ratio).
ImageSize NetworkInputSize(ImageSize image, const PreprocessOptions& options);

}  // namespace spade
