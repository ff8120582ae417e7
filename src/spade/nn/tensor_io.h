// Conversions between tensors and the tensor-free containers of core/ and io/.
#pragma once

#include <ATen/core/Tensor.h>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/io/npy.h"

namespace spade {

// .npy array → float32 CPU tensor of the same shape (any numeric dtype is converted to float32).
at::Tensor NpyToTensor(const NpyArray& array);
// Float tensor (any device/dtype) → float32 .npy array of the same shape.
NpyArray TensorToNpy(const at::Tensor& tensor);

// [H, W], [1, H, W] or [1, 1, H, W] tensor ↔ map containers.
InverseDepthMap TensorToInverseDepth(const at::Tensor& map, bool metric);
DepthMap TensorToDepthMap(const at::Tensor& depth_m);  // values <= 0 or non-finite are invalid
// (DepthMap → tensor: DepthMapToTensor in geometry/baselines.h.)

}  // namespace spade
