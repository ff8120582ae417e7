// Conversions between tensors and the tensor-free containers of core/ and io/: the project's one copy of each.
//
// Maps are read from [H, W], [1, H, W] or [1, 1, H, W] tensors of any device and floating dtype (as float32 on
// the CPU). Images are HWC in core/ (image.h) and [1, C, H, W] (channels first, as the networks take them) here.
#pragma once

#include <ATen/core/Tensor.h>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/io/npy.h"

namespace spade {

// .npy array → float32 CPU tensor of the same shape (any numeric dtype is converted to float32).
at::Tensor NpyToTensor(const NpyArray& array);

InverseDepthMap TensorToInverseDepth(const at::Tensor& map, bool metric);
DepthMap TensorToDepthMap(const at::Tensor& depth_m);  // metres; values <= 0 or non-finite are invalid
at::Tensor DepthMapToTensor(const DepthMap& map);      // [1, 1, H, W] float32 CPU, invalid pixels 0

at::Tensor ImageToTensor(const ImageU8& image);  // [1, C, H, W] uint8 CPU
at::Tensor ImageToTensor(const ImageF& image);   // [1, C, H, W] float32 CPU
// [C, H, W] or [1, C, H, W] uint8 tensor (any device) → image; other dtypes throw (rounding is the caller's).
ImageU8 TensorToImageU8(const at::Tensor& image);
// [H, W] (one channel), [C, H, W] or [1, C, H, W] tensor (any device, floating dtype) → float32 image.
ImageF TensorToImageF(const at::Tensor& image);

}  // namespace spade
