// Tensor-free bilinear resizing with align_corners = true, the rule the evaluation uses to bring a prediction
// to the ground-truth size (SPEC §2: "upsampled bilinear (align_corners true)").
#pragma once

#include "spade/core/image.h"

namespace spade {

// Resizes every channel of `image` to `target` with bilinear interpolation whose corner pixels coincide:
// along one axis with input size n and output size m,
//   scale = (n − 1)/(m − 1) (float32; 0 when m = 1),  x = scale·o (double),  i0 = floor(x),
//   i1 = min(i0 + 1, n − 1),  λ1 = float(x − i0),  λ0 = 1 − λ1,
// and out = λh0·(λw0·a + λw1·b) + λh1·(λw0·c + λw1·d) in float32 (rows outer), with fused multiply-adds:
// bit for bit what LibTorch 1.13's CPU kernel does for NCHW tensors with several channels. Its single-channel
// path orders the additions differently, so there results differ by at most a few float32 ulp.
// NaN and infinities propagate as in the reference: an output is NaN when either tap on either axis is NaN,
// even one with weight 0. A size equal to the input's copies the image.
// Throws when the image is empty or `target` is empty.
ImageF ResizeBilinearAlignCorners(const ImageF& image, ImageSize target);

}  // namespace spade
