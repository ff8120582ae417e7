// Rasterisation of sparse metric points into a dense map, exactly as the SPADE authors' data loader (SPEC §2).
//
// For each point in order: (row, col) = (int(v·H'/H), int(u·W'/W)), products in double, int() truncating toward
// zero, where HxW is the points' frame and H'xW' the target; points outside the frame or the target are dropped
// (also those in (−1, 0), which int() alone would keep); a later point overwrites an earlier one at the same
// pixel. Points with a non-finite coordinate or a depth that is not finite and > 0 are dropped too (0 marks an
// empty pixel). Tensor-valued: the output feeds global alignment directly.
#pragma once

#include <ATen/core/Tensor.h>

#include <vector>

#include "spade/core/sparse_points.h"

namespace spade {

struct RasterStats {
  long long written = 0;      // points written (including those that overwrote an earlier point)
  long long overwritten = 0;  // writes onto an already filled pixel; filled pixels = written − overwritten
  long long dropped_outside = 0;  // outside the target after scaling
  long long dropped_invalid = 0;  // non-finite coordinate, or depth not finite and > 0
};

// Returns [1, 1, H', W'] float32 depth in metres (0 = empty) on the CPU. `stats` may be null.
at::Tensor RasterizeSparse(const SparsePoints& points, ImageSize target, RasterStats* stats);

// A batch: [B, 1, H', W'], one element per entry of `frames`; `stats` (may be null) gets one entry per element.
at::Tensor RasterizeSparseBatch(const std::vector<SparsePoints>& frames, ImageSize target,
                                std::vector<RasterStats>* stats);

// The inverse for a raster [1, 1, H, W] or [H, W]: one point per non-zero pixel at its centre (c + 0.5, r + 0.5),
// in row-major order, frame HxW. Rasterising the result into the same size gives the raster back.
SparsePoints SparseFromRaster(const at::Tensor& raster_m);

}  // namespace spade
