#include "spade/geometry/sparse_raster.h"

#include <ATen/ATen.h>

#include <cmath>

#include "spade/util/check.h"

namespace spade {

at::Tensor RasterizeSparse(const SparsePoints& points, ImageSize target, RasterStats* stats) {
  SPADE_CHECK(!target.Empty(), "sparse rasterisation: target size ", target.ToString(), " is empty");
  SPADE_CHECK(!points.frame.Empty(), "sparse rasterisation: the points have no frame size");
  at::Tensor out = at::zeros({1, 1, target.height, target.width}, at::kFloat);
  float* data = out.data_ptr<float>();
  std::vector<std::uint8_t> filled(static_cast<size_t>(target.NumPixels()), 0);
  RasterStats s;
  for (const SparsePoint& p : points.points) {
    if (!std::isfinite(p.u) || !std::isfinite(p.v) || !std::isfinite(p.depth_m) || !(p.depth_m > 0.0f)) {
      ++s.dropped_invalid;
      continue;
    }
    // double products as Python's float: row·H'/H, left to right.
    const double rv = static_cast<double>(p.v) * target.height / points.frame.height;
    const double cu = static_cast<double>(p.u) * target.width / points.frame.width;
    const double rt = std::trunc(rv), ct = std::trunc(cu);
    // A negative coordinate is outside the frame, though int() would truncate one in (−1, 0) onto row/column 0.
    if (rv < 0 || cu < 0 || rt >= target.height || ct >= target.width) {
      ++s.dropped_outside;
      continue;
    }
    const size_t i = static_cast<size_t>(rt) * target.width + static_cast<size_t>(ct);
    ++s.written;
    if (filled[i]) ++s.overwritten;
    filled[i] = 1;
    data[i] = p.depth_m;
  }
  if (stats != nullptr) *stats = s;
  return out;
}

at::Tensor RasterizeSparseBatch(const std::vector<SparsePoints>& frames, ImageSize target,
                                std::vector<RasterStats>* stats) {
  SPADE_CHECK(!frames.empty(), "sparse rasterisation: empty batch");
  std::vector<at::Tensor> maps;
  std::vector<RasterStats> all(frames.size());
  for (size_t b = 0; b < frames.size(); ++b) maps.push_back(RasterizeSparse(frames[b], target, &all[b]));
  if (stats != nullptr) *stats = std::move(all);
  return at::cat(maps, 0);
}

SparsePoints SparseFromRaster(const at::Tensor& raster_m) {
  SPADE_CHECK(raster_m.defined() && raster_m.dim() >= 2, "sparse raster must be [H, W] or [1, 1, H, W]");
  const int64_t h = raster_m.size(-2), w = raster_m.size(-1);
  SPADE_CHECK(raster_m.numel() == h * w, "sparse raster: one frame expected, got ", raster_m.sizes());
  const at::Tensor r = raster_m.reshape({h, w}).to(at::kFloat).cpu().contiguous();
  const float* d = r.data_ptr<float>();
  SparsePoints out;
  out.frame = {static_cast<int>(h), static_cast<int>(w)};
  for (int64_t y = 0; y < h; ++y) {
    for (int64_t x = 0; x < w; ++x) {
      const float v = d[y * w + x];
      if (v != 0.0f) out.points.push_back({static_cast<float>(x + 0.5), static_cast<float>(y + 0.5), v});
    }
  }
  return out;
}

}  // namespace spade
