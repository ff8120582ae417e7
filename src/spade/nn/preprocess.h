// Image preprocessing for Depth Anything V2 and SPADE (SPEC.md §1 and §2).
#pragma once

#include <ATen/core/Tensor.h>

#include "spade/core/image.h"
#include "spade/nn/preprocess_options.h"

namespace spade {

// RGB 8-bit image → normalised float32 tensor [1, 3, h, w] on CPU.
//   kOfficial: x/255 in float64, bicubic resize (A = −0.75, half-pixel centres, replicated border) in float64,
//              normalise in float64, cast to float32 (the official code's order).
//   kFixed:    x/255 and normalisation in float32, then bilinear (align_corners false, no antialias) resize.
at::Tensor PreprocessImage(const ImageU8& image, const PreprocessOptions& options);

// Bilinear resize with align_corners = true of a [B, C, H, W] or [B, H, W] tensor to `size` (how network
// outputs are brought back to the image resolution).
at::Tensor ResizeAlignCorners(const at::Tensor& map, ImageSize size);
// The same for one [1, 1, h, w] (or [1, h, w]) float map, written into `out` (size.NumPixels() floats, row-major):
// the frame-size result is made once, in the caller's buffer, with no intermediate tensor.
void ResizeAlignCornersInto(const at::Tensor& map, ImageSize size, float* out);

}  // namespace spade
